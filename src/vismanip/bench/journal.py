"""The trials file of a campaign: every finished trial, one JSON line each, as it completes.

A campaign that keeps a trials file (``vismanip bench ... --json OUT`` keeps ``OUT.trials.jsonl``)
can be stopped at any moment, by Ctrl-C or by killing the process, and continued later with
``--resume``: the trials already in the file are not run again. The file is JSON lines: a header
that says which campaign it belongs to (``vismanip_trials``: the format's version, and
:func:`campaign_header`'s fields), then one :meth:`TrialResult.as_dict
<vismanip.bench.campaign.TrialResult.as_dict>` per line in the order the trials finished.

A resumed campaign gives the same numbers as one that was never stopped: trial ``i`` depends only
on the campaign's seed and ``i`` (:func:`vismanip.bench.campaign.trial_rng`), and every trial of a
campaign with a trials file, run now or read back, goes through the same JSON round trip
(:func:`plain`), so the results in memory are the same too.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["FORMAT_VERSION", "TrialJournal", "campaign_header", "plain", "trials_file_for"]

log = logging.getLogger(__name__)

FORMAT_VERSION = 1

# the header fields that must agree for a file to be resumed (the others only describe the run)
_IDENTITY = ("scenario", "scenario_sha1", "task", "skill", "seed", "trials", "skill_options", "calibration", "link")


def trials_file_for(json_path: str | Path) -> Path:
    """The trials file kept beside a campaign's JSON output: ``OUT.json`` -> ``OUT.trials.jsonl``."""
    p = Path(json_path)
    return p.with_name((p.stem if p.suffix == ".json" else p.name) + ".trials.jsonl")


def plain(obj: Any) -> Any:
    """``obj`` as plain JSON values, the way a trials file line reads back: numpy scalars and
    arrays to Python numbers and lists, tuples to lists, keys to strings. NaN and infinities stay
    floats (JSON lines written with ``allow_nan``), as the tasks' summaries expect them."""
    if isinstance(obj, dict):
        return {str(k): plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [plain(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return plain(obj.tolist())
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        return float(obj)
    if obj is None or isinstance(obj, str):
        return obj
    raise TypeError(f"trials file: cannot write a {type(obj).__name__} ({obj!r}) as JSON")


def campaign_header(scenario, skill: str, trials: int, seed: int, skill_options: dict[str, Any] | None,
                    link: dict[str, Any] | None, executor: dict[str, Any]) -> dict[str, Any]:
    """The header line of a campaign's trials file.

    ``scenario_sha1`` fingerprints the whole scenario (a TOML file edited between two runs, an
    ``--object`` added, another calibration mode: another campaign). ``executor`` is recorded but
    not compared: a campaign may be resumed with another executor or worker count (the trials do
    not depend on them)."""
    return {
        "vismanip_trials": FORMAT_VERSION,
        "scenario": scenario.name,
        "scenario_sha1": hashlib.sha1(repr(scenario).encode()).hexdigest(),
        "task": scenario.task,
        "skill": skill,
        "seed": int(seed),
        "trials": int(trials),
        "skill_options": plain(dict(skill_options or {})),
        "calibration": scenario.calibration,
        "link": plain(link),
        "executor": plain(executor),
    }


def _describe(value: Any) -> str:
    return json.dumps(value, sort_keys=True) if isinstance(value, (dict, list)) else repr(value)


class TrialJournal:
    """A campaign's trials file (see the module doc), opened for appending.

    Parameters
    ----------
    path : the file.
    header : :func:`campaign_header` of the campaign about to run.
    resume : False: start a new file (refused when ``path`` exists: it may hold an interrupted
        campaign); True: continue the campaign in ``path`` (refused when it is missing or belongs
        to another campaign; a last line cut short by a kill is dropped).

    Attributes
    ----------
    finished : the trials read back from the file, as :meth:`TrialResult.as_dict` dicts by index.
    """

    def __init__(self, path: str | Path, header: dict[str, Any], resume: bool = False) -> None:
        self.path = Path(path)
        self.header = header
        self.finished: dict[int, dict[str, Any]] = {}
        if resume:
            if not self.path.is_file():
                raise ValueError(f"resume: no trials file {str(self.path)!r} to continue (run without --resume to start)")
            self.finished = self._read()
        elif self.path.exists():
            raise ValueError(
                f"trials file {str(self.path)!r} exists (an interrupted campaign?): continue it with --resume, "
                "or delete it to start again")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        # (re)write the header and the trials read back, then append: a torn last line goes away
        tmp = self.path.with_name(f".{self.path.name}.{os.getpid()}.tmp")
        with tmp.open("w") as f:
            for line in (header, *self.finished.values()):
                f.write(json.dumps(line) + "\n")
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, self.path)
        self._file = self.path.open("a")

    def _read(self) -> dict[int, dict[str, Any]]:
        lines = self.path.read_text().splitlines()
        try:
            head = json.loads(lines[0]) if lines else None
        except json.JSONDecodeError:
            head = None
        if not isinstance(head, dict) or "vismanip_trials" not in head:
            raise ValueError(f"resume: {str(self.path)!r} is not a vismanip trials file (its first line is no campaign header)")
        if head["vismanip_trials"] != FORMAT_VERSION:
            raise ValueError(f"resume: {str(self.path)!r} is a trials file of format {head['vismanip_trials']!r}; "
                             f"this vismanip reads format {FORMAT_VERSION}")
        differ = [k for k in _IDENTITY if head.get(k) != self.header.get(k)]
        if differ:
            what = "; ".join(f"{k} {_describe(head.get(k))} there, {_describe(self.header.get(k))} here" for k in differ)
            raise ValueError(f"resume: {str(self.path)!r} holds another campaign ({what}): resume it with the "
                             "command that started it, or delete the file to start this one")
        out: dict[int, dict[str, Any]] = {}
        for n, text in enumerate(lines[1:], start=2):
            try:
                d = json.loads(text)
            except json.JSONDecodeError:
                if n == len(lines):  # the process was killed while writing it
                    log.warning("%s: dropping the last line, cut short", self.path)
                    break
                raise ValueError(f"resume: {str(self.path)!r} line {n} is not JSON: {text[:60]!r}") from None
            index = d.get("index") if isinstance(d, dict) else None
            if not isinstance(index, int) or not 0 <= index < self.header["trials"] or d.get("seed") != self.header["seed"]:
                raise ValueError(f"resume: {str(self.path)!r} line {n} is no trial of this campaign "
                                 f"(index {index!r}, seed {d.get('seed') if isinstance(d, dict) else None!r})")
            out.setdefault(index, d)
        return out

    def append(self, trial: dict[str, Any]) -> dict[str, Any]:
        """Write one finished trial (a :meth:`TrialResult.as_dict`) and return it as it reads back."""
        line = json.dumps(plain(trial))
        self._file.write(line + "\n")
        self._file.flush()
        os.fsync(self._file.fileno())
        return json.loads(line)

    def close(self) -> None:
        self._file.close()

    def __enter__(self) -> TrialJournal:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

