"""Per-DoF NPC tuning: G_p and T_LP for the smallest reference error that keeps every perturbed plant stable.

The study names "individual tuning" of NPC per DoF as its next step; the RTHS benchmark judges a
loop over at least 20 perturbed plants. Coordinate descent: for each DoF in turn, each candidate
G_p (then T_LP) of that DoF, the others held, is run on the same Monte Carlo plants; the
candidate with the smallest mean NRMS reference error among those with every plant stable is
kept. Every evaluation is a sweep in the tuning's folder, so an interrupted tuning resumes; without the
J-criteria (`score` reads none of them, and they cost more than the runs: docs/PERFORMANCE.md).
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path

from rths_common.paramfiles import with_overrides
from rths_common.params import DOFS, Parameters
from rths_study.errors import SweepIncompleteError, SweepStoreError
from rths_study.measures import Row
from rths_study.spec import plan, split_key
from rths_study.sweep import Runner

PLANTS = ('transfer.f_n=normal(10,1)', 'transfer.zeta=normal(0.7,0.07)', 'contact.k_y=uniform(588600,981000)',
          'exp.k_p_par=normal(8650,865)', 'exp.k_p_per=normal(1e6,1e5)')
"""The perturbed plants (issue 15.3: actuator f_n and ζ, contact stiffness, coupling stiffness): ±10 % (1 sd)
on the actuator and the couplings, ±25 % on the ground stiffness, every DoF alike."""
GAINS = (0.0, 50.0, 100.0, 200.0, 400.0, 800.0, 1600.0, 3200.0)
"""Candidate G_p per DoF (N·s/m, N·m·s/rad)."""
LAGS = (0.01, 0.02, 0.05, 0.1, 0.2)
"""Candidate T_LP per DoF (s)."""
Say = Callable[[str], None]


@dataclass
class Score:
    """A gain set over the plants: how many stayed stable, and the mean NRMS reference error per DoF."""

    stable: int
    runs: int
    nrms_ref: dict[str, float]
    deviation_y: float

    @property
    def feasible(self) -> bool:
        """Every plant stable."""
        return self.stable == self.runs

    @property
    def cost(self) -> float:
        """The mean over the DoFs of the mean NRMS reference error (inf when a plant diverged)."""
        return sum(self.nrms_ref.values()) / len(self.nrms_ref) if self.feasible else math.inf


def score(rows: list[Row]) -> Score:
    """The score of one candidate's runs: verdicts, NRMS reference errors, deviation (no J-criterion)."""
    stable = [r for r in rows if r['verdict'] == 'stable']

    def mean(key: str) -> float:
        values = [r[key] for r in stable if isinstance(r[key], float) and math.isfinite(r[key])]
        return sum(values) / len(values) if values else math.nan

    return Score(len(stable), len(rows), {d: mean(f'nrms_ref_{d}') for d in DOFS}, mean('deviation_y'))


@dataclass
class Step:
    """One coordinate of the descent: which parameter, what each candidate scored, what was kept."""

    key: str
    scores: dict[str, Score]
    kept: str


@dataclass
class Tuning:
    """The default and the tuned gains and how they score over the plants."""

    g_p: tuple[float, float, float]
    t_lp: tuple[float, float, float]
    default_g_p: tuple[float, float, float]
    default_t_lp: tuple[float, float, float]
    default: Score
    tuned: Score
    steps: list[Step] = field(default_factory=list)

    def overlay(self) -> str:
        """The tuned gains as a ROS 2 parameter file, an overlay on any scenario (--params-file)."""
        def triple(values: tuple[float, float, float]) -> str:
            return '[' + ', '.join(repr(float(v)) for v in values) + ']'

        return ('# NPC gains per DoF [x, y, phi] found by rths tune npc (docs/ANALYSIS.md, "Tuning")\n'
                '/**:\n  ros__parameters:\n    npc:\n'
                f'      g_p: {triple(self.g_p)}\n      t_lp: {triple(self.t_lp)}\n')

    def to_dict(self) -> dict[str, object]:
        """Plain data for tune.json."""
        return asdict(self)


def _evaluate(runner: Runner, base: Parameters, key: str, values: list[str], plants: list[str], runs: int,
              seed: int, folder: Path, criteria: bool = False) -> dict[str, Score]:
    grid = [f'{key}={",".join(values)}'] if values else []
    p = plan(base, grid, plants, seed, runs if plants else 1)
    try:
        outcome = runner.sweep(p, folder, criteria=criteria)
    except SweepStoreError:  # an earlier tuning with other options: replace it
        outcome = runner.sweep(p, folder, overwrite=True, criteria=criteria)
    if not outcome.complete:
        raise SweepIncompleteError(f'{outcome.missing} runs of {folder} did not finish (rerun to complete them)',
                                   outcome.interrupted)
    by_value: dict[str, list[Row]] = {}
    for row in outcome.rows:
        by_value.setdefault(row['overrides'].get(key, ''), []).append(row)
    return {value: score(found) for value, found in by_value.items()}


def step_text(key: str, was: str, chosen: str, scores: dict[str, Score]) -> str:
    """One coordinate's outcome as the tuning tells it: the value kept, or the value chosen over the one before."""
    verb = f'kept {chosen}' if chosen == was else f'chose {chosen} (was {was})'
    return (f'{key}: {verb}: mean NRMS ref error {scores[chosen].cost:.4g}, '
            f'{scores[chosen].stable}/{scores[chosen].runs} stable')


def _text(value: float) -> str:
    return repr(int(value)) if float(value).is_integer() else repr(float(value))


def tune(base: Parameters, runner: Runner, folder: Path, plants: list[str] | None = None, runs: int = 20,
         seed: int = 0, gains: tuple[float, ...] = GAINS, lags: tuple[float, ...] = LAGS, rounds: int = 1,
         say: Say | None = None, criteria: bool = False) -> Tuning:
    """Coordinate descent over G_p then T_LP, DoF by DoF (y first: the study's oscillation is vertical).

    ``criteria``: its sweeps compute the J-criteria too (the same choice; tables with their columns).
    """
    base = with_overrides(base, **{'npc.enabled': 'true'})
    plants = list(PLANTS if plants is None else plants)
    default = _evaluate(runner, base, '', [], plants, runs, seed, folder / 'default', criteria)['']
    current, steps = base, []
    for r in range(rounds):
        for dof in ('y', 'x', 'phi'):
            for name, candidates in (('npc.g_p', gains), ('npc.t_lp', lags)):
                key = f'{name}.{dof}'
                schema_key, index = split_key(key)
                now = getattr(current.npc, schema_key.split('.')[1])[index]
                values = list(dict.fromkeys([_text(now), *(_text(v) for v in candidates)]))
                scores = _evaluate(runner, current, key, values, plants, runs, seed, folder / f'round{r}-{key}',
                                    criteria)
                kept = min(values, key=lambda v: (scores[v].cost, v != _text(now)))
                if not math.isfinite(scores[kept].cost):
                    kept = _text(now)
                current = with_overrides(current, **{schema_key: json.dumps(
                    [float(kept) if i == index else v for i, v in enumerate(getattr(current.npc,
                                                                                    schema_key.split('.')[1]))])})
                steps.append(Step(key, scores, kept))
                if say:
                    say(step_text(key, _text(now), kept, scores))
    tuned = _evaluate(runner, current, '', [], plants, runs, seed, folder / 'tuned', criteria)['']
    return Tuning(current.npc.g_p, current.npc.t_lp, base.npc.g_p, base.npc.t_lp, default, tuned, steps)
