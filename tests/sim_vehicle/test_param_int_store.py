"""Integer parameters store a float as ArduPilot's AP_Param::set_float does: + 0.01 away from
zero, then truncation (GUID_OPTIONS 3.7 is 3, not 4; 3.995 is 4; QA found 3.7 stored as 4)."""

import pytest

from mavobs.model.params import load_vehicle
from sim_vehicle.params import default_table


@pytest.mark.parametrize("value, stored", [(3.7, 3.0), (3.995, 4.0), (8.0, 8.0), (7.99999, 8.0),
                                           (0.4, 0.0)])
def test_integer_parameter_from_a_float(value, stored):
    t = default_table(load_vehicle("ekbf_smc"))
    assert t.set("GUID_OPTIONS", value) == stored

