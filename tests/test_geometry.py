import math

import pytest

from vgt import GeometryError, ModuleGeometry


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"batten": math.nan}, "batten"),
        ({"longeron": math.inf}, "longeron"),
        ({"batten": -1.0}, "batten"),
        ({"longeron": 200.0}, "longeron"),  # <= batten / 2
        ({"actuator_min": 700.0}, "actuator_min"),  # >= max
        ({"joint_offset": -1.0}, "joint_offset"),
        ({"actuator_max": "x"}, "actuator_max"),
    ],
)
def test_invalid_geometry_names_the_field(kwargs, field):
    args = dict(
        batten=475.0, longeron=475.0, joint_offset=82.0, actuator_min=493.0, actuator_max=665.0
    )
    args.update(kwargs)
    with pytest.raises(GeometryError) as info:
        ModuleGeometry(**args)
    assert info.value.name == field
    assert field in str(info.value)
