"""Scenarios: the paper preset, TOML round trip, and every bad input refused up front."""

import subprocess
from dataclasses import fields
from pathlib import Path
import sys

import pytest

from sim_bridge import scenario as sc


def test_paper_preset_is_section_v():
    s = sc.preset("paper")
    assert (s.search.N, s.search.Lx, s.search.Ly, s.world.targets, s.world.M) == (5, 20, 20, 20, 5)
    assert (s.world.phi, s.world.pkill, s.search.pc, s.search.pf, s.search.theta, s.search.T, s.search.T_f, s.experiment.runs) == (
        2.0, 0.2, 0.8, 0.1, 0.95, 3, 250, 50)
    assert s.experiment.strategies == ("cooperative", "greedy", "random")


def test_toml_round_trip_gives_the_same_scenario(tmp_path):
    s = sc.apply_sets(sc.preset("paper"), ["T=4", "w_c=0.5", "strategies=greedy,random"])
    f = tmp_path / "s.toml"
    f.write_text(s.to_toml())
    assert sc.load(f) == s


def test_set_reads_like_the_paper():
    s = sc.apply_sets(sc.preset("paper"), ["T=4", "pkill=0.1", "attack_metric=euclidean"])
    assert s.search.T == 4 and s.world.pkill == 0.1 and s.world.attack_metric == "euclidean"
    assert s.search.strategy_params("greedy").T == 1 and s.search.strategy_params("greedy").w_c == 0.0
    assert s.search.strategy_params("cooperative:T=2:w_c=0").T == 2


BAD = [
    (["pc=0.1", "pf=0.2"], "pc"),
    (["pc=0.1"], "pc"),  # equal to pf
    (["Lx=3"], "Lx"),
    (["Ly=2"], "Ly"),
    (["targets=401"], "targets"),
    (["pkill=1.5"], "pkill"),
    (["pf=-0.1"], "pf"),
    (["theta=2"], "theta"),
    (["strategies=cooperative,sneaky"], "strategies"),
    (["strategies=cooperative:Q=3"], "strategies"),
    (["pk=0.3"], "pk"),
    (["T=0"], "T"),
    (["T=2.5"], "T"),
    (["N=0"], "N"),
    (["M=-1"], "M"),
    (["force_offset=0"], "force_offset"),
    (["force_cutoff=-1"], "force_cutoff"),
    (["force_cutoff=2.5"], "force_cutoff"),
    (["strategies=cooperative:force_cutoff=-3"], "strategies"),
    (["confirm=maybe"], "confirm"),
    (["attack_metric=manhattan"], "attack_metric"),
    (["w_c=nan"], "w_c"),
    (["w_e=abc"], "w_e"),
    (["runs=0"], "runs"),
    (["p0=1"], "p0"),
    (["lat0=91"], "lat0"),
    (["lon0=200"], "lon0"),
    (["cell_size=0"], "cell_size"),
    (["altitude=0"], "altitude"),
]


@pytest.mark.parametrize("sets, field", BAD)
def test_bad_values_are_refused_naming_the_field(sets, field):
    with pytest.raises(sc.ScenarioError) as e:
        sc.apply_sets(sc.preset("paper"), sets)
    assert str(e.value).startswith(field)
    assert "\n" not in str(e.value)


def test_a_misspelt_key_suggests_the_right_one(tmp_path):
    f = tmp_path / "typo.toml"
    f.write_text("pkil = 0.3\n")
    with pytest.raises(sc.ScenarioError, match=r"pkil: unknown field \(did you mean 'pkill'\?\)"):
        sc.load(f)


def test_malformed_files_are_refused_with_the_file_name(tmp_path):
    f = tmp_path / "broken.toml"
    f.write_text("pc = = 3\n")
    with pytest.raises(sc.ScenarioError, match="broken.toml: not valid TOML"):
        sc.load(f)
    with pytest.raises(sc.ScenarioError, match="no such scenario file"):
        sc.load(tmp_path / "missing.toml")
    f.write_bytes(b"\xff\xfe\x00")
    with pytest.raises(sc.ScenarioError, match="broken.toml"):
        sc.load(f)


def run_cli(*args, cwd=None):
    return subprocess.run(
        [sys.executable, "-m", "sim_bridge.cli", *args], capture_output=True, text=True,
        timeout=120, cwd=cwd,
    )


@pytest.mark.parametrize("sets, field", BAD[:6] + BAD[8:11])
def test_cli_refuses_bad_scenarios_in_one_line_with_status_2(sets, field, tmp_path):
    args = [a for kv in sets for a in ("--set", kv)]
    r = run_cli("experiment", *args, "--out", str(tmp_path / "out"))
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"coopsearch: error: {field}")
    assert "Traceback" not in r.stderr
    assert not (tmp_path / "out").exists()  # refused before anything ran


def test_cli_unknown_preset_and_missing_file(tmp_path):
    r = run_cli("experiment", "--preset", "nope")
    assert r.returncode == 2 and "unknown preset 'nope'" in r.stderr
    r = run_cli("experiment", "--scenario", str(tmp_path / "x.toml"))
    assert r.returncode == 2 and "no such scenario file" in r.stderr


def test_scenario_command_prints_loadable_toml(tmp_path):
    r = run_cli("scenario", "--set", "T=5")
    assert r.returncode == 0
    f = tmp_path / "s.toml"
    f.write_text(r.stdout)
    assert sc.load(f).search.T == 5


@pytest.mark.parametrize("command", ["experiment", "scenario"])
def test_every_subcommand_has_help(command):
    r = run_cli(command, "--help")
    assert r.returncode == 0 and "--set" in r.stdout


def test_a_config_toml_written_before_the_configuration_split_loads_and_is_written_the_same():
    """config.toml of an experiment run before the scenario became typed parts."""
    old = Path(__file__).parent / "data" / "config-before-restructure.toml"
    s = sc.load(old)
    assert s == sc.preset("paper")
    # written the same, but for the radio's keys (added since, at their defaults)
    new_lines = s.to_toml().splitlines()
    radio = {f"{k} = {v}" for k, v in (("comm_range", "inf"), ("comm_loss", "0.0"),
                                         ("comm_delay", "0"), ("comm_relay", "false"))}
    assert [ln for ln in new_lines if ln not in radio] == old.read_text(encoding="utf-8").splitlines()
    assert radio <= set(new_lines)
    assert s.search.T_f == 250 and s.world.pkill == 0.2 and s.placement.cell_size == 30.0


def test_every_scenario_key_belongs_to_exactly_one_part():
    keys = [k for k, _ in sc.KEYS]
    assert len(keys) == len(set(keys))
    for part, cls in sc.PARTS.items():
        owned = {k for k, owner in sc.KEYS if owner == part}
        assert owned == {f.name for f in fields(cls)}, part
    assert list(sc.Scenario().to_dict()) == keys


def test_version_comes_from_the_package_metadata():
    from importlib.metadata import version

    r = run_cli("--version")
    assert r.returncode == 0 and r.stdout.strip() == f"coopsearch {version('coopsearch')}"


def test_scenario_list_names_every_preset_with_a_line_of_description(tmp_path):
    r = run_cli("scenario", "--list", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    lines = r.stdout.splitlines()
    assert [ln.split()[0] for ln in lines] == sc.presets()
    assert all(len(ln.split(None, 1)) == 2 for ln in lines)  # a description after each name
    assert "Section V" in lines[sc.presets().index("paper")]
    r = run_cli("scenario", "--list", "--set", "T=4")
    assert r.returncode == 2 and "--list" in r.stderr


def _options():
    """(command, option, action) of every option of every coopsearch subcommand."""
    import argparse

    from sim_bridge.cli import build_parser
    from sim_bridge.cli.help import parsers

    for p in parsers(build_parser()):
        for a in p._actions:
            if a.option_strings and a.help is not argparse.SUPPRESS:
                yield p.prog, a.option_strings[-1], a


def test_every_option_has_help_and_shows_its_default():
    from sim_bridge.cli.help import default_text

    seen = 0
    for prog, option, action in _options():
        seen += 1
        assert action.help and action.help.strip(), (prog, option)
        if option in ("--help", "--version"):
            continue
        assert default_text(action) or "default" in action.help.lower(), (prog, option)
    assert seen > 60
    def shown(*argv):
        return " ".join(run_cli(*argv, "--help").stdout.split())

    assert "(default: all cores; 1: none)" in shown("sweep") and "(required)" in shown("sweep")
    assert "(default: off)" in shown("experiment")
    assert "(default: 10.0)" in shown("upload")  # the ground's options too


def test_every_autopilot_option_defaults_to_ardupilot():
    defaults = {(prog, a.default) for prog, option, a in _options() if option == "--autopilot"}
    assert {p.split()[-1] for p, _ in defaults} == {"run", "demo", "plan"}
    assert {d for _, d in defaults} == {"ardupilot"}


def test_a_subcommand_alone_parses_as_with_every_subcommand():
    from sim_bridge.cli import build_parser

    argv = ["run", "--seed", "3", "--transport", "mavlink", "--loss", "0.1", "--out", "x"]
    full, alone = build_parser().parse_args(argv), build_parser("run").parse_args(argv)
    assert {k: v for k, v in vars(full).items() if k != "func"} == \
        {k: v for k, v in vars(alone).items() if k != "func"}
