"""Differential conformance: the fake autopilot answers as real PX4 and ArduCopter SITL do.

The probes of tests/conformance/probes.py (the exchanges the ground, MAVSDK and MAVProxy
rely on: heartbeats and modes, command results, the mission protocol, streams and
rates) run against a fake vehicle and against the matching real SITL, booted once per
flavour for the whole module. Every row must agree, or its difference must have a reason
(tests.conformance.report.KNOWN). docs/conformance.md must say what the suite observes:
the slow tests check both columns against the real SITL; a fast test checks the fake's
column, so a change to the fake cannot leave the table stale either.

``COOPSEARCH_WRITE_CONFORMANCE=1`` rewrites docs/conformance.md from the run instead of
checking it (``python -m tests.conformance --write`` does the same outside pytest).
"""

from __future__ import annotations

import fnmatch
import os

import pytest

from conformance.report import DIFFERS, DOC, KNOWN, TIMING, parse, render, stale_rows
from conformance.run import FLAVOURS, Observation, observe, observe_fake
from conformance.targets import missing_sitl

WRITE = os.environ.get("COOPSEARCH_WRITE_CONFORMANCE") == "1"
FAST_SPEEDUP = 20.0  # the fake alone: its answers do not depend on the speedup


@pytest.fixture(scope="module")
def observed(tmp_path_factory):
    """``observed(flavour)``: the comparison, run once per flavour for the module."""
    cache: dict[str, Observation] = {}

    def get(flavour: str) -> Observation:
        missing = missing_sitl(flavour)
        if missing:
            pytest.skip(f"set {missing} to compare the fake with {flavour} SITL")
        if flavour not in cache:
            cache[flavour] = observe(flavour, tmp_path_factory.mktemp(f"conformance-{flavour}"))
        return cache[flavour]

    get.cache = cache
    return get


@pytest.mark.slow
@pytest.mark.timeout(600)
@pytest.mark.parametrize("flavour", FLAVOURS)
def test_the_fake_answers_as_real_sitl_or_the_difference_has_a_reason(observed, flavour):
    obs = observed(flavour)
    errors = [r for r in obs.real.exact_rows.items() if r[0].endswith("probe error")]
    assert not errors, f"a probe failed against {flavour} SITL: {errors}\n{obs.real_output}"
    unexplained = [f"{r.aspect}: fake {r.fake!r}, real {r.real!r}" for r in obs.rows if r.verdict == DIFFERS]
    assert not unexplained, "differences without a reason:\n" + "\n".join(unexplained)
    assert len(obs.rows) > 80  # every probe ran to its end on both sides


@pytest.mark.slow
@pytest.mark.timeout(600)
@pytest.mark.parametrize("flavour", FLAVOURS)
def test_the_conformance_document_says_what_real_sitl_and_the_fake_answer(observed, flavour):
    obs = observed(flavour)
    if WRITE:
        if set(observed.cache) == set(FLAVOURS):
            DOC.write_text(render({f: o.rows for f, o in observed.cache.items()},
                                  {f: o.durations for f, o in observed.cache.items()}))
        return
    stale = stale_rows(parse(DOC.read_text()), flavour, obs.rows)
    assert not stale, ("docs/conformance.md is stale (COOPSEARCH_WRITE_CONFORMANCE=1 rewrites it):\n"
                       + "\n".join(stale))


@pytest.mark.parametrize("flavour", FLAVOURS)
def test_the_conformance_document_says_what_the_fake_answers(flavour):
    fake = observe_fake(flavour, speedup=FAST_SPEEDUP)
    doc = parse(DOC.read_text()).get(flavour, {})
    assert doc, f"docs/conformance.md has no table for {flavour}"
    stale = [f"{a}: the fake answers {v!r}, the document says {doc[a][0]!r}" if a in doc else f"{a}: not in the document"
             for a, v in fake.exact_rows.items() if doc.get(a, ("",))[0] != v.replace("|", "/")]
    assert not stale, ("docs/conformance.md is stale (COOPSEARCH_WRITE_CONFORMANCE=1 rewrites it):\n"
                       + "\n".join(stale))


def test_every_known_difference_is_still_one_the_document_lists():
    """A reason kept for a difference that went away would hide the next one."""
    doc = parse(DOC.read_text())
    for flavour, reasons in KNOWN.items():
        listed = [a for a, (_f, _r, verdict) in doc.get(flavour, {}).items() if verdict != "same"
                  and not verdict.startswith("same")]
        unused = [p for p in reasons if p not in TIMING and not any(fnmatch.fnmatchcase(a, p) for a in listed)]
        assert not unused, f"{flavour}: reasons for differences the document no longer shows: {unused}"
