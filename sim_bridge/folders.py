"""Output folders: where a command writes, checked before anything runs, and what in
them is the project's (the files a run, an experiment, a plan or a sweep writes)."""

from __future__ import annotations

import re
from pathlib import Path

from mission_ctrl.plans.formats import mission_formats

# the files a run, an experiment, a plan or a sweep writes in its folder (and vehicle-N.*)
OUTPUT_FILES = ("status.json", "config.toml", "run.csv", "summary.json", "map.png", "map-own.png",
                "search.geojson", "summary.csv", "runs.csv", "figures.png", "sweep.csv",
                "sweep.png", "vary.json", "view.jsonl.gz")


_VEHICLE_FILE = re.compile(r"vehicle-\d+(\.[a-z]+)$")


def output_files(out: Path) -> list[Path]:
    """The files in ``out`` that this project's runs, experiments and plans write
    (and temporary files of theirs left by a kill)."""
    suffixes = {s for fmt in mission_formats() for s in fmt.suffixes}
    found = []
    for p in sorted(Path(out).iterdir()) if Path(out).is_dir() else []:
        name = p.name
        if name.startswith(".") and name.endswith(".tmp"):
            name = name[1:].rsplit(".", 2)[0]
        m = _VEHICLE_FILE.match(name)
        if p.is_file() and (name in OUTPUT_FILES or (m and m.group(1) in suffixes)):
            found.append(p)
    return found


def new_folder_name(kind: str) -> Path:
    """A folder here named for the command (``kind``) and the time, not taken yet."""
    import time

    stem = f"coopsearch-{kind}-{time.strftime('%Y%m%d-%H%M%S')}"
    out, n = Path(stem), 1
    while out.exists():
        n += 1
        out = Path(f"{stem}-{n}")
    return out


def out_folder(out: Path | None, kind: str, force: bool = False, reuse: bool = False) -> Path:
    """:func:`prepare_out` of ``out``, or of a new folder here named for the command
    (``kind``) and the time."""
    return prepare_out(new_folder_name(kind) if out is None else out, force=force, reuse=reuse)


_BEFORE_FIRST_STEP = {"status.json", "config.toml", "run.csv"}


def discard_unstarted(out: Path, created: bool) -> bool:
    """Undo the folder of a run that could not start (its link refused): if the run's
    files in ``out`` are only what it writes before its first step (status.json,
    config.toml, run.csv with its header only), remove them, and the folder too if the
    run ``created`` it and nothing else is there. Returns whether they were removed."""
    out = Path(out)
    try:
        ours = output_files(out)
        if not {p.name for p in ours} <= _BEFORE_FIRST_STEP:
            return False
        run_csv = out / "run.csv"
        if run_csv.exists() and run_csv.read_bytes().count(b"\n") > 1:
            return False
        for p in ours:
            p.unlink()
        if created and not any(out.iterdir()):
            out.rmdir()
    except OSError:
        return False
    return True


def prepare_out(out: Path, force: bool = False, reuse: bool = False) -> Path:
    """Check an ``--out`` folder before anything runs, create it, and (``force``) remove the
    files a previous run left there. A folder that holds a run's files is refused unless
    ``force`` (or ``reuse``: a sweep resumes in its own folder); a folder that cannot be
    created or written is refused: a one-line UsageError naming ``out`` (and ``force``)."""
    from mission_ctrl.config import UsageError
    from mission_ctrl.plans.files import check_writable_folder

    out = Path(out)
    if out.exists() and not out.is_dir():
        raise UsageError("{out} {path}: exists and is not a folder", path=out)
    used = [] if reuse else output_files(out)
    if used and not force:
        names = ", ".join(p.name for p in used[:4]) + (", ..." if len(used) > 4 else "")
        raise UsageError("{out} {path}: already holds a run's files ({names}); give {force} "
                         "to remove them first, or choose another folder", path=out, names=names)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise UsageError("{out} {path}: cannot create the folder ({why})", path=out,
                         why=e.strerror or e) from None
    check_writable_folder(out, "out")
    for p in used:
        p.unlink(missing_ok=True)
    return out
