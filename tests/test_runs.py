"""The run layer (:mod:`sim_bridge.runs`): the runner table, the one summary schema every
runner writes, and the one check of the MAVLink loop's options."""

import csv

import pytest

from mission_ctrl.config import ConfigError
from sim_bridge import api
from sim_bridge.runs import RUNNERS, LoopOptions, runner_for
from sim_bridge.runs.direct import DirectRunner
from sim_bridge.runs.mavlink_ground import GroundRunner
from sim_bridge.runs.mavlink_onboard import OnboardRunner

VEHICLE_FIELDS = {"index", "sysid", "alive", "lost", "lost_at_step", "cells"}
DANGEROUS = api.scenario(Lx=12, Ly=12, N=3, M=4, targets=6, pkill=0.5, T_f=25)


def test_the_table_gives_each_transport_and_planners_its_runner():
    assert runner_for(None) is DirectRunner
    assert runner_for(LoopOptions()) is GroundRunner
    assert runner_for(LoopOptions(planners="onboard")) is OnboardRunner
    assert set(RUNNERS) == {("direct", "ground"), ("mavlink", "ground"), ("mavlink", "onboard")}


def test_planners_without_a_runner_are_refused_naming_the_known_ones():
    with pytest.raises(ConfigError, match=r"no runner for transport mavlink with swarm planners "
                                          r"\(known: direct/ground, mavlink/ground, mavlink/onboard\)"):
        runner_for(LoopOptions(planners="swarm"))


@pytest.mark.parametrize("seed", range(6))
def test_a_direct_summary_says_of_each_vehicle_its_cells_up_to_the_row_it_was_lost_at(tmp_path, seed):
    """With threats that kill half the time, over six seeds: a lost vehicle's cells end
    with the one it was lost over (row ``lost_at_step``), a survivor's has every row, and
    run.csv's alive column falls at exactly those rows."""
    res = api.run(DANGEROUS, "cooperative", seed=seed, out=tmp_path / "run")
    with open(tmp_path / "run" / "run.csv") as f:
        alive = [int(r["alive"]) for r in csv.DictReader(f)]
    vehicles = res.summary["vehicles"]
    assert [v["sysid"] for v in vehicles] == [1, 2, 3]
    for v in vehicles:
        assert set(v) == VEHICLE_FIELDS
        if v["alive"]:
            assert v["lost"] is None and v["lost_at_step"] is None and len(v["cells"]) == 26
        else:
            assert v["lost"] == "flight termination"
            assert len(v["cells"]) == v["lost_at_step"] + 1
    for t in range(1, 26):
        lost_now = sum(v["lost_at_step"] == t for v in vehicles)
        assert alive[t - 1] - alive[t] == lost_now


def test_somebody_is_lost_in_those_seeds():
    """The seeds above test the lost vehicles' records only if some vehicle is lost."""
    lost = [v for seed in range(6) for v in api.run(DANGEROUS, seed=seed).summary["vehicles"]
            if not v["alive"]]
    assert len(lost) >= 3


@pytest.mark.parametrize("opts, message", [
    (LoopOptions(loss=1.0), r"^loss: 1.0: must be in \[0, 1\)$"),
    (LoopOptions(lockstep=False, speedup=0), r"^speedup: 0: must be in \(0, 1000\]$"),
    (LoopOptions(latency_ms=-1), r"^latency_ms: -1: must be in \[0, 10000\]$"),
    (LoopOptions(planners="swarm"), r"^planners: 'swarm': must be one of ground, onboard$"),
    (LoopOptions(vehicles=2), r"^vehicles: 2: a count >= 1, with connect$"),
    (LoopOptions(connect=("udpin:127.0.0.1:14550",), loss=0.1), r"^loss, latency_ms: act on"),
    (LoopOptions(planners="onboard", gcs="udpout:127.0.0.1:14550"), r"^planners='onboard': without gcs"),
])
def test_the_loop_options_check_names_the_option_and_its_rule(opts, message):
    with pytest.raises(ConfigError, match=message):
        opts.check()


def test_good_loop_options_pass_their_check_unchanged():
    opts = LoopOptions(lockstep=False, speedup=20.0, loss=0.1, latency_ms=50.0)
    assert opts.check() is opts
