"""Tracking compensation judged over uncertainty (docs/MODEL.md §14): the issue's targets, with the fast engine.

Prints, each measured in this one run:

1. the nominal plant: every method with and without NPC, the disc's peak y deviation from the
   reference (fidelity, what the table leads with) and the peak y tracking error q_IP − q'_IP;
2. a seeded Monte Carlo of perturbed actuators (default 20: per DoF f_n = 10 Hz ±20 %, ζ = 0.7
   ±30 %, delay 0–5 ms, uniform), each method with and without NPC: stable plants, the median and
   the worst peak y deviation, and the median ratio to NPC alone on the same plant;
3. what the compensator costs per exchange inside the transfer block (the scalar engine's CPU
   time with it less without, interleaved, best of --repeat);
4. ILC over --trials trials (the law of `rths ilc`, each trial a fast run): with NPC and without
   on the nominal plant, with NPC on two perturbed ones; per trial the peak and RMS tracking
   error in y and x, and the last trial's in % of the first's.

With ``--rig stewart`` the same on the Stewart platform's loop (the fast rig engine, its supervisor
off), for each leg servo of ``--servo`` (default both): the perturbed actuator is the legs' servo,
every leg alike (docs/MODEL.md §14): the lag's f_n ±20 % and ζ ±30 %, the cascade's gains designed
for such an f_n and ζ (`rths_stewart.legs.cascade_design`), and a delay of the setpoints of 0–5 ms
(``stewart.delay``, whole samples). The cost is inside the rig's driver.

Targets (issue 20): nominal ``inverse`` without NPC stable with peak y deviation ≤ 0.01 mm; over
the perturbed plants at least one method stable on 20/20 with NPC, its median peak y deviation
≤ 30 % of NPC alone (goal ≤ 10 %); ILC on the nominal plant with NPC: the last of 10 trials' peak y
tracking error ≤ 10 % of the first's.

    .venv/bin/python bench/compensation.py [--plants 20] [--seed 20] [--repeat 3] [--trials 10] [--only-ilc]
    .venv/bin/python bench/compensation.py --rig stewart [--servo lag|cascade|both] [--plants 20]
"""

from __future__ import annotations

import argparse
import random
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from rths_common import config
from rths_common.paramfiles import with_overrides
from rths_common.params import Parameters
from rths_engine.engine import Simulation
from rths_engine.fast import simulate
from rths_engine.fast_rig import simulate_loop
from rths_study.compensation import cascade_designed
from rths_study.ilc_trials import run_trials

METHODS = ('none', 'inverse', 'lead', 'ats')
Plant = dict[str, str]


LOOP: Plant = {}
"""Overrides of every run but the reference: the loop (`--rig`, `--servo`), set by `main`."""


def scenario(name: str) -> Parameters:
    params, _ = config.resolve(config.config_dir(), name, [], [])
    return with_overrides(params, **LOOP) if name != 'reference' else params


def plants(count: int, seed: int, dt: float) -> list[Plant]:
    """Per DoF f_n ±20 %, ζ ±30 % about the nominal 10 Hz / 0.7, a delay of 0–5 ms in whole samples; seeded."""
    rng = random.Random(seed)
    drawn = []
    for _ in range(count):
        f_n = [10.0 * (1.0 + rng.uniform(-0.2, 0.2)) for _ in range(3)]
        zeta = [0.7 * (1.0 + rng.uniform(-0.3, 0.3)) for _ in range(3)]
        delay = [round(rng.uniform(0.0, 5e-3) / dt) for _ in range(3)]
        drawn.append({'transfer.f_n': repr(f_n), 'transfer.zeta': repr(zeta), 'transfer.delay': repr(delay)})
    return drawn


def servos(count: int, seed: int, dt: float) -> list[Plant]:
    """The legs' servo, every leg alike: f_n ±20 %, ζ ±30 % (the cascade designed for them), 0–5 ms late; seeded."""
    rng = random.Random(seed)
    drawn = []
    for _ in range(count):
        f_n, zeta = 10.0 * (1.0 + rng.uniform(-0.2, 0.2)), 0.7 * (1.0 + rng.uniform(-0.3, 0.3))
        delay = round(rng.uniform(0.0, 5e-3) / dt)
        plant = {'stewart.f_n': repr(f_n), 'stewart.zeta': repr(zeta), 'stewart.delay': repr(delay)}
        if LOOP.get('stewart.servo') == 'cascade':
            plant.update(cascade_designed(with_overrides(scenario('npc'), **plant)))
        drawn.append(plant)
    return drawn


def measured(params: Parameters, reference: np.ndarray) -> tuple[float, float] | None:
    """(peak |y_N − y_N,ref|, peak |e_track,y|) in m, or None where the run diverged."""
    run = simulate_loop(params)
    if run.diverged or run.stopped:
        return None
    track = run.column('q_ip_y') - run.column('q_ip_actual_y')
    return float(np.max(np.abs(run.column('y_num') - reference))), float(np.max(np.abs(track)))


def nominal(reference: np.ndarray) -> None:
    print('nominal plant (10 Hz, 0.7, no delay): peak y deviation from the reference / peak y tracking error (mm)')
    for base in ('no_npc', 'npc'):
        cells = []
        for method in METHODS:
            got = measured(with_overrides(scenario(base), **{'compensation.method': method}), reference)
            cells.append(f'{method} {"diverged" if got is None else f"{1e3 * got[0]:.4f} / {1e3 * got[1]:.4f}"}')
        print(f'  {base:7s} ' + ' | '.join(cells))


def monte_carlo(count: int, seed: int, reference: np.ndarray) -> None:
    dt = scenario('npc').run.dt
    drawn = servos(count, seed, dt) if LOOP else plants(count, seed, dt)
    print(f'\n{count} perturbed plants (seed {seed}): stable, median / worst peak y deviation (mm), '
          'median ratio to NPC alone on the same plant')
    for base in ('no_npc', 'npc'):
        results: dict[str, list[float | None]] = {}
        for method in METHODS:
            results[method] = []
            for plant in drawn:
                got = measured(with_overrides(scenario(base), **plant, **{'compensation.method': method}), reference)
                results[method].append(None if got is None else got[0])
        npc_alone = [with_overrides(scenario('npc'), **plant) for plant in drawn] if base == 'no_npc' else None
        alone = ([None if (g := measured(p, reference)) is None else g[0] for p in npc_alone] if npc_alone is not None
                 else results['none'])
        for method in METHODS:
            values = results[method]
            stable = [v for v in values if v is not None]
            ratios = [v / a for v, a in zip(values, alone, strict=True) if v is not None and a is not None]
            diverged = [i for i, v in enumerate(values) if v is None]
            median = f'{1e3 * statistics.median(stable):.4f} / {1e3 * max(stable):.4f}' if stable else '-'
            ratio = f'{100 * statistics.median(ratios):.1f} %' if ratios else '-'
            where = f'  diverged on plants {diverged}' if diverged else ''
            print(f'  {base:7s} {method:8s} stable {len(stable):2d}/{count}  {median}  vs NPC alone {ratio}{where}')


def cost(repeat: int) -> None:
    """CPU seconds of 1 s of npc in the scalar engine per method, interleaved; the difference per exchange."""
    short = with_overrides(scenario('npc'), **{'run.t_stop': '1.0'})
    best = {m: float('inf') for m in METHODS}
    for _ in range(repeat):
        for method in METHODS:
            params = with_overrides(short, **{'compensation.method': method})
            start = time.process_time()
            Simulation(params).run()
            best[method] = min(best[method], time.process_time() - start)
    exchanges = short.run.exchanges
    where = "the rig's driver" if LOOP else 'the transfer block'
    print(f'\nthe compensator inside {where}, scalar engine, npc over 1 s (best of {repeat}, CPU):')
    for method in METHODS:
        extra = (best[method] - best['none']) / exchanges
        print(f'  {method:8s} {best[method]:.3f} s  {1e6 * best[method] / exchanges:.2f} µs per exchange'
              + ('' if method == 'none' else f'  (+{1e6 * extra:.2f} µs)'))


ILC_PLANTS: tuple[tuple[str, dict[str, str]], ...] = (
    ('npc', {}), ('no_npc', {}), ('npc', {'transfer.f_n': '12', 'transfer.zeta': '0.5'}),
    ('npc', {'transfer.f_n': '8', 'transfer.zeta': '0.9', 'transfer.delay': '50'}))
"""ILC's series: the nominal plant with NPC and without, two perturbed plants with NPC (delay 50 samples: 5 ms)."""


def ilc_series(trials: int) -> None:
    """ILC's series (`run_trials`, as `rths ilc`): the error per trial, the last against the first."""
    print(f'\nILC over {trials} trials (compensation.ilc.* defaults), peak / RMS tracking error (mm) per trial:')
    with tempfile.TemporaryDirectory() as folder:
        for n, (base, plant) in enumerate(ILC_PLANTS):
            rows = run_trials(with_overrides(scenario(base), **plant), trials, Path(folder) / str(n))
            name = f'{base} {" ".join(f"{k}={v}" for k, v in plant.items()) or "nominal"}'
            if rows[-1]['diverged']:
                print(f'  {name}: diverged in trial {len(rows)}')
                continue
            ys = ' '.join(f'{r["peak_e_track_y_mm"]:.4f}/{r["rms_e_track_y_mm"]:.4f}' for r in rows)
            first, last = rows[0], rows[-1]
            print(f'  {name}\n    y: {ys}\n    last in % of the first: ' + ', '.join(
                f'{what} {dof} {100 * last[f"{what}_e_track_{dof}_mm"] / first[f"{what}_e_track_{dof}_mm"]:.1f} %'
                for dof in ('y', 'x') for what in ('peak', 'rms')))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--plants', type=int, default=20)
    parser.add_argument('--seed', type=int, default=20)
    parser.add_argument('--repeat', type=int, default=3)
    parser.add_argument('--trials', type=int, default=10, help="ILC's trials per plant (0: no ILC series)")
    parser.add_argument('--only-ilc', action='store_true', help='the ILC series alone')
    parser.add_argument('--rig', choices=('none', 'stewart'), default='none',
                        help="the Cartesian twin, or the Stewart platform's loop (fast rig engine, supervisor off)")
    parser.add_argument('--servo', choices=('lag', 'cascade', 'both'), default='both',
                        help="the legs' servo (--rig stewart)")
    options = parser.parse_args()
    start = time.perf_counter()
    reference = simulate(scenario('reference')).column('y_num')  # the disc on an ideal actuator, for every loop
    print(f'(fast engine compiled and the reference run in {time.perf_counter() - start:.1f} s)')
    loops = [{}] if options.rig == 'none' else [
        {'run.rig': 'stewart', 'stewart.backend': 'sim', 'safety.enabled': 'false', 'stewart.servo': servo}
        for servo in (('lag', 'cascade') if options.servo == 'both' else (options.servo,))]
    for loop in loops:
        LOOP.clear()
        LOOP.update(loop)
        if loop:
            print(f'\n=== the Stewart platform, {loop["stewart.servo"]} servo ===')
        if not options.only_ilc:
            nominal(reference)
            monte_carlo(options.plants, options.seed, reference)
            cost(options.repeat)
    if options.trials and options.rig == 'none':  # ILC's series on the Cartesian twin (the platform's: not run)
        LOOP.clear()
        ilc_series(options.trials)
    print(f'\n{time.perf_counter() - start:.0f} s in all')


if __name__ == '__main__':
    main()
