import json

import numpy as np
import pytest

from vgt.cli import main


def test_fk_json(capsys):
    assert main(["fk", "--lengths", "500", "560", "620", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    np.testing.assert_allclose(out["tip"], [804.9190, -5.2549, 102.5016], atol=1e-4)
    assert np.array(out["rotations"]).shape == (1, 3, 3)


def test_ik_json_round_trip(capsys):
    assert main(["fk", "--lengths", "500", "560", "620", "600", "510", "530", "--json"]) == 0
    nodes = json.loads(capsys.readouterr().out)["nodes"]
    assert main(["ik", "--nodes", *[str(v) for row in nodes for v in row], "--json"]) == 0
    act = json.loads(capsys.readouterr().out)["actuators"]
    np.testing.assert_allclose(act, [[500, 560, 620], [600, 510, 530]], atol=1e-8)


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["fk", "--lengths", "nan", "500", "500"], "finite"),
        (["fk", "--lengths", "500", "500"], "multiple of 3"),
        (["fk", "--lengths", "100", "100", "900"], "cannot be assembled"),
        (["fk", "--lengths", "1200", "1200", "1200"], "no solution on the assembly branch"),
        (["ik", "--nodes", "4000", "0", "0"], "not reachable"),
        (["ik", "--nodes", "-5", "0", "0"], "behind the base"),
        (["fk", "--lengths", "a", "b", "c"], "invalid float"),
        (["fk"], "required"),
    ],
)
def test_bad_input_is_one_line_exit_2(capsys, argv, needle):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert needle in err
    assert err.count("\n") == 1 and "Traceback" not in err
