"""Regenerate ``coopsearch_dialect/coopsearch.py`` from ``coopsearch.xml`` with pymavlink's mavgen.

Run ``python -m coopsearch_dialect.regenerate`` after editing the XML. The included
``common.xml`` (and what it includes) is taken from the installed pymavlink, so the
generated module matches the pymavlink the project depends on.
"""

from __future__ import annotations

import shutil
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent


def regenerate() -> Path:
    """Generate the Python module and return its path."""
    import pymavlink
    from pymavlink.generator import mavgen

    defs = Path(pymavlink.__file__).resolve().parent / "dialects" / "v20"
    with tempfile.TemporaryDirectory() as tmp:
        tmpdir = Path(tmp)
        for name in ("common.xml", "standard.xml", "minimal.xml"):
            shutil.copy(defs / name, tmpdir / name)
        shutil.copy(HERE / "coopsearch.xml", tmpdir / "coopsearch.xml")
        out = tmpdir / "coopsearch"
        opts = mavgen.Opts(str(out), wire_protocol="2.0", language="Python3", validate=True)
        if not mavgen.mavgen(opts, [str(tmpdir / "coopsearch.xml")]):
            raise SystemExit("mavgen failed")
        target = HERE / "coopsearch.py"
        text = out.with_suffix(".py").read_text()
        # pytest rewrites the asserts of an installed plugin's package: not of this module
        target.write_text(text.replace("DO NOT EDIT\n", "DO NOT EDIT\n\nPYTEST_DONT_REWRITE\n", 1))
    return target


if __name__ == "__main__":
    print(regenerate())
