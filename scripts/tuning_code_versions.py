"""Why the tuning ledger counts three code versions where the training code was one.

``auvctl tune`` records each trial's ``training_fingerprint()``: the episode code and the
trainers, every source file except those ``NOT_IN_EPISODES`` lists.  A trial loop that was
started before a new module was added (and listed there) still hashes that module: its
``fingerprint`` module is the one it imported.  The studies of 2026-12-22 ran while
``evaluation/confirm_archive.py`` (the confirm command's bookkeeping, imported by no
training or episode) was written; their trials carry two fingerprints beside the
unchanged one.  This recomputes them: today's sources, that one file as of a commit, hashed
as the running loops hashed it.

    python scripts/tuning_code_versions.py dc3c015 a697c71
"""

from __future__ import annotations

import hashlib
import subprocess
import sys

from auvctl.evaluation import fingerprint as fp

FILE = "evaluation/confirm_archive.py"
KEY = "auvctl.evaluation/confirm_archive.py"


def as_the_loops_hashed(rev: str) -> tuple[str, str]:
    """(code fingerprint, training fingerprint) with ``FILE`` as of ``rev`` hashed in."""
    text = subprocess.run(["git", "show", f"{rev}:{FILE}"], capture_output=True, check=True)
    skip = fp.NOT_IN_EPISODES - {KEY}
    files = fp.source_files()
    h = hashlib.sha256()
    for key, f in files:
        if key not in skip:
            h.update(key.encode())
            h.update(text.stdout if key == KEY else f.read_bytes())
    code = h.hexdigest()[:16]
    t = hashlib.sha256(code.encode())
    for key in fp.TRAINING_FILES:
        t.update(key.encode())
        t.update(dict(files)[key].read_bytes())
    return code, t.hexdigest()[:16]


if __name__ == "__main__":
    print(f"today: training fingerprint {fp.training_fingerprint()}")
    for rev in sys.argv[1:]:
        code, train = as_the_loops_hashed(rev)
        print(f"{rev}: {FILE} hashed in: code {code}, training fingerprint {train}")
