"""Every profile's artifact keys are what they were: a change of layout or names moves no stored result.

``tests/data/profile_keys.json`` holds, per profile, the key of its whole settings, of each of its
settings, of the source datasets' and the targets' settings and the file name of its PI loop, as
computed at the commit it names (every profile's keys but smoke's are those of 5103239, before the
chapters' stages moved into ``experiment/stages/``; smoke's moved at 93b1b7b on purpose, when it ran
chapter 11 on every 2nd target).
The committed bundles and every stored artifact are named by these keys. Regenerate it only for a
change that is meant to move results: ``python tests/test_profile_keys.py --write``.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

from vexcite import experiment as ex

KEYS = Path(__file__).parent / "data" / "profile_keys.json"


def profile_keys(name: str) -> dict[str, str]:
    """The keys of profile ``name`` (this function must run on the commit the file was made at too:
    it uses only names the package exported then)."""
    p = ex.get_profile(name)
    settings = p.settings()
    keys = {"profile": ex.artifact_key(settings),
            "source datasets": ex.artifact_key(p.settings(*ex.DATA_SETTINGS)),
            "targets": ex.artifact_key(p.settings(*ex.TARGET_SETTINGS)),
            "loop pi": ex.loop_path(p, "pi").name}
    keys.update({f"setting {k}": ex.artifact_key(p.settings(k)) for k in sorted(settings)
                 if k != "weather_files"})  # the files are in the profile key (a derived entry)
    return keys


def _profiles() -> list[str]:
    return sorted(json.loads(KEYS.read_text())["profiles"]) if KEYS.is_file() else []


@pytest.mark.parametrize("name", _profiles())
def test_the_profiles_artifact_keys_are_unchanged(name):
    from vexcite.builda import builda_folder

    if name == "paper-mlp-typical" and builda_folder() is None:
        pytest.skip("paper-mlp-typical's keys hold its weather files' contents; name a BuilDa folder (VEXCITE_BUILDA)")
    recorded = json.loads(KEYS.read_text())["profiles"][name]
    assert profile_keys(name) == recorded


if __name__ == "__main__" and sys.argv[1:] == ["--write"]:
    import subprocess

    commit = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True, check=True).stdout.strip()
    doc = {"commit": commit, "profiles": {n: profile_keys(n) for n in ex.PROFILES}}
    KEYS.write_text(json.dumps(doc, indent=1) + "\n")
    print(f"wrote {KEYS} ({len(doc['profiles'])} profiles, commit {commit[:10]})")
