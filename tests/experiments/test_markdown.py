"""The claim rows as Markdown: `mavobs experiment NAME --markdown` (the real CLI) and the
renderer of saved `--json` rows (python -m mavobs.experiments.markdown), with bad files refused
in one line."""

import json
import subprocess
import sys

from mavobs import cli
from mavobs.experiments import markdown


def test_markdown_of_a_run_has_every_row_its_quote_and_the_count(capsys):
    assert cli.main(["experiment", "iecon2006", "--quick", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert cli.main(["experiment", "iecon2006", "--quick", "--markdown"]) == 0
    doc = capsys.readouterr().out
    paper = [r for r in rows if not r["beyond"]]
    held = sum(r["holds"] for r in paper)
    assert doc.startswith("## iecon2006: ")
    assert f"{held}/{len(paper)} claims of the paper hold" in doc
    for r in paper:
        assert f"### {r['claim']} — {'holds' if r['holds'] else 'does not hold'}" in doc
        assert f"> {r['quote']}" in doc
        if not r["holds"]:
            assert f"- **why**: {r['why']}" in doc
    for r in rows:
        if r["beyond"]:
            assert f"| {r['claim'].replace('|', chr(92) + '|')} |" in doc


def test_saved_rows_render_and_bad_files_are_one_line(tmp_path):
    rows = [{"experiment": "x", "claim": "a", "holds": True, "beyond": False, "quote": "q",
             "where": "Fig. 1", "paper": "< 2 s", "measured": "1 s", "reading": {"eps": 0.05},
             "envelope": {"text": "holds for eps in [0.01, 0.1]"}, "ci95": [1.0, 1.5],
             "condition": "c", "why": ""},
            {"experiment": "x", "claim": "b | c", "holds": False, "beyond": True,
             "measured": "2 s"}]
    good = tmp_path / "rows.json"
    good.write_text(json.dumps(rows))
    doc = markdown.render(markdown.load_rows([str(good)]))
    assert "1/1 claims of the paper hold (1 rows beyond the paper" in doc
    assert "> q (Fig. 1)" in doc and "- **readings**: eps = 0.05" in doc
    assert "- **95 % interval**: [1, 1.5]" in doc and "| b \\| c | 2 s | no |" in doc
    bad = tmp_path / "bad.json"
    for text in ("{not json", json.dumps({"a": 1}), json.dumps([{"claim": "a"}])):
        bad.write_text(text)
        p = subprocess.run([sys.executable, "-m", "mavobs.experiments.markdown", str(good), str(bad)],
                           capture_output=True, text=True, timeout=120)
        assert p.returncode == 2 and p.stdout == "", p.stdout
        lines = p.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith(f"mavobs: {bad}: not "), p.stderr
    p = subprocess.run([sys.executable, "-m", "mavobs.experiments.markdown", str(tmp_path / "none.json")],
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 2 and "cannot read" in p.stderr and "Traceback" not in p.stderr
