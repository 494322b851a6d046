"""The bench's command line: --help and an unknown option end at once, without running a case."""

import pytest

from benchmarks import bench


def test_help_prints_the_cases_and_runs_nothing(capsys):
    with pytest.raises(SystemExit) as exit_:
        bench.main(["--help"])
    assert exit_.value.code == 0
    assert "loop_lockstep_n" in capsys.readouterr().out


@pytest.mark.parametrize("option", ["--scalin", "--fast"])  # no abbreviations either
def test_an_unknown_option_is_an_error(option):
    with pytest.raises(SystemExit) as exit_:
        bench.main([option])
    assert exit_.value.code == 2


def test_scaling_is_an_option():
    assert bench.parse_args(["--scaling"]).scaling and not bench.parse_args([]).scaling
