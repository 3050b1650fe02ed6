"""Reading qm's layered configs the way the C++ processes do: `--config a.toml --config b.toml`
means b's keys override a's; tables merge key by key, arrays and values are replaced whole.

    load_layered(["config/wbc.toml", "results/x/ours/wbc_mu.toml"])["wbc"]["mu"]
    files_of(args, "--config")   # the files a launch file's process args pass with a flag

(Relative paths inside a file are relative to that file for the C++ readers; load_layered does
not resolve them.)"""

import tomllib
from pathlib import Path

from qmtools.paths import SOURCE_DIR

__all__ = ["merge", "load_layered", "files_of"]


def merge(base, overlay):
    """base with overlay's keys on top: tables (dicts) merged recursively, anything else
    (values, arrays, arrays of tables) replaced whole. Neither input is modified."""
    out = dict(base)
    for k, v in overlay.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k] = merge(out[k], v)
        else:
            out[k] = v
    return out


def load_layered(paths):
    """The merged contents of the TOML files `paths`, later files overriding earlier ones."""
    doc = {}
    for p in paths:
        doc = merge(doc, tomllib.loads(Path(p).read_text()))
    return doc


def files_of(args, flag, source_dir=SOURCE_DIR):
    """Every value given to `flag` in a process's argument list, in order, with the launch
    files' ${QM_SOURCE_DIR} expanded."""
    return [args[i + 1].replace("${QM_SOURCE_DIR}", str(source_dir))
            for i, a in enumerate(args[:-1]) if a == flag]
