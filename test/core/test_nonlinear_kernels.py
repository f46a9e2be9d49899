"""The nonlinear blocks' compiled batch simulations give what their real-time states give."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from stewart_emulator.core.registry import block_from_dict

CASES = [
    {"effect": "rate_limit", "max_rate": 0.05},
    {"effect": "backlash", "width": 0.003},
    {"effect": "hysteresis", "width": 0.002},
    {"effect": "hysteresis", "width": 0.003, "transition": 0.4},
    {"effect": "hysteresis", "width": 0.003, "transition": 0.2, "beta": 0.5},
    {"effect": "hysteresis", "width": 0.002, "transition": 0.1, "beta": 1.6},
    {"effect": "friction", "freq_hz": 6.0, "damping": 0.7, "coulomb": 0.5},
]


@pytest.mark.parametrize("spec", CASES, ids=[c["effect"] + ("-" + "-".join(
    f"{k}{v:g}" for k, v in c.items() if k not in ("effect",)) if len(c) > 2 else "")
    for c in CASES])
def test_batch_simulate_equals_stepping(spec):
    block = block_from_dict(spec)
    dt = 0.002
    t = np.arange(0.0, 4.0, dt)
    x = 0.01 * np.sin(2 * np.pi * 1.3 * t) + 0.004 * np.sin(2 * np.pi * 5.1 * t)
    pos = np.stack([x, -0.5 * x], axis=1)
    vel = np.gradient(pos, dt, axis=0)
    acc = np.gradient(vel, dt, axis=0)
    batch = block.simulate(dt, pos, vel, acc)
    state = block.new_state(dt, pos[0])
    steps = [state.step(pos[i], vel[i], acc[i]) for i in range(t.shape[0])]
    for k, name in enumerate(("position", "velocity")):
        stepped = np.array([s[k] for s in steps])
        assert np.allclose(batch[k], stepped, atol=1e-9), name
    # the effect is really there: the output differs from the input
    assert np.max(np.abs(batch[0] - pos)) > 1e-4


@pytest.mark.parametrize("beta", [0.3, 0.5, 0.8, 1.0, 1.6])
def test_hysteresis_loop_step_solves_its_rule(beta):
    """The exact step equals a fine explicit integration of the Bouc-Wen rule
    ``ds = (dx - beta |dx| s - (1 - beta) dx |s|) / transition`` (error O(h^2) of the
    midpoint rule: 2e-5 steps of a 0.3 transition), across a reversal and the crossing of 0."""
    from stewart_emulator.core.effects.hysteresis import dahl_step, loop_step

    tr = 0.3
    for s0, dx in ((0.9, -0.5), (-0.7, 0.2), (0.2, 0.4), (-1.0, 1.5), (0.5, -0.05)):
        n = 20000
        h = dx / n
        s = s0
        for _ in range(n):
            def f(z):
                return (h - beta * abs(h) * z - (1 - beta) * h * abs(z)) / tr
            s = s + f(s + 0.5 * f(s))
        assert loop_step(s0, dx, tr, beta) == pytest.approx(s, abs=1e-8)
    # beta = 1 is the Dahl loop: ds/dx = (sign(dx) - s) / transition, exactly
    assert dahl_step(0.3, -0.2, tr) == pytest.approx(-1 + 1.3 * np.exp(-0.2 / tr), abs=1e-15)


def _kernel_cases():
    """Each compiled column kernel with inputs that reach all of its branches: a two-tone
    travel with small noise (so the play engages and releases, the rate limit acts and lets
    go, friction sticks and slips, the loop reverses), then a hold (zero increments)."""
    from stewart_emulator.core.effects import backlash, friction, hysteresis, rate_limit

    dt = 0.001
    t = np.arange(0.0, 3.0, dt)
    rng = np.random.default_rng(17)
    x = 0.01 * np.sin(2 * np.pi * 1.3 * t) + 0.004 * np.sin(2 * np.pi * 5.1 * t)
    x = np.concatenate([x + 2e-5 * rng.standard_normal(t.shape), np.full(200, x[-1])])
    v = np.gradient(x, dt)
    a = np.gradient(v, dt)
    cases = [("backlash", backlash._play_column, (x, v, 0.0015)),
             ("rate_limit", rate_limit._rate_limit_column, (x, v, a, dt, 0.05))]
    for coulomb in (0.05, 0.5, 5.0):
        cases.append((f"friction-c{coulomb:g}", friction._friction_column,
                      (x, dt, 2 * np.pi * 6.0, 0.7, coulomb, friction.SUBSTEPS)))
    for beta in (0.3, 0.5, 1.0, 1.6):
        cases.append((f"hysteresis-b{beta:g}", hysteresis._loop_column, (x, 4e-4, beta)))
    return cases


@pytest.mark.parametrize("case", _kernel_cases(), ids=lambda c: c[0])
def test_compiled_kernel_equals_its_plain_python(case, monkeypatch):
    """numba's compiled kernel and its plain-Python original (``py_func``; the function
    itself under NUMBA_DISABLE_JIT=1 or without numba) give the same numbers.  No fastmath:
    the same IEEE operations in the same order, so equal up to the last bits of libm's
    exp/log1p/expm1 in the hysteresis step, which the loop's relaxation does not grow
    (|ds/ds0| <= 1): 1e-12 of the output's scale bounds it with a thousandfold margin."""
    from stewart_emulator.core.effects import hysteresis, jit

    _, kernel, args = case
    if jit.COMPILED:  # numba on: really compiled, so the two paths are compared
        from numba.core import config
        assert hasattr(kernel, "py_func") == (not config.DISABLE_JIT)
    compiled = kernel(*args)
    plain = getattr(kernel, "py_func", kernel)
    # the hysteresis column calls loop_step: take its plain version too
    monkeypatch.setattr(hysteresis, "loop_step",
                        getattr(hysteresis.loop_step, "py_func", hysteresis.loop_step))
    python = plain(*args)
    compiled = compiled if isinstance(compiled, tuple) else (compiled,)
    python = python if isinstance(python, tuple) else (python,)
    for c, p in zip(compiled, python, strict=True):
        scale = max(float(np.max(np.abs(p))), 1e-300)
        assert np.max(np.abs(c - p)) <= 1e-12 * scale


def _fresh_python(code: str) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_DISABLE_JIT"}
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          cwd=str(Path(__file__).resolve().parents[2]), env=env)


def test_numba_is_imported_on_a_kernels_first_call_and_before_an_emulators_first_tick():
    """Loading a model does not import numba (0.3 s of every command's start that runs no
    kernel); the first kernel call does, and compiled kernels calling kernels (hysteresis'
    column calls its step) are compiled with compiled callees; the real-time emulator imports
    it as it is made, not at a tick."""
    first_call = _fresh_python("""
import sys
import numpy as np
from stewart_emulator.core.model import Model
from stewart_emulator.core.effects import hysteresis, jit
assert 'numba' not in sys.modules, 'imported with the model'
assert jit.COMPILED
out = hysteresis._loop_column(np.linspace(0, 1e-3, 50), 4e-4, 0.5)
assert 'numba' in sys.modules and np.all(np.isfinite(out))
from numba.core.registry import CPUDispatcher
# numba types a callee that is a dispatcher (a _Kernel would be an untyped global name)
assert isinstance(hysteresis.loop_step, CPUDispatcher)
assert isinstance(hysteresis._loop_column, CPUDispatcher)
""")
    assert first_call.returncode == 0, first_call.stderr
    emulator = _fresh_python("""
import sys
from stewart_emulator.core.model import Model
from stewart_emulator.core.emulator import Emulator
assert 'numba' not in sys.modules
Emulator(Model.load('config/models/mpi_reduced_fb5.yaml'))
assert 'numba' in sys.modules, 'the emulator did not prepare the kernels'
from numba.core.registry import CPUDispatcher
from stewart_emulator.core.effects import full_dynamics
assert isinstance(full_dynamics.step_kernel, CPUDispatcher)  # imported by name: resolved too
""")
    assert emulator.returncode == 0, emulator.stderr


def test_a_switch_to_the_complete_model_at_run_time_compiles_and_loads_nothing():
    """The emulator, made with the reduced model, has the complete model's tick kernel loaded
    already (``jit.on_prepare``): switching to ``mpi_full`` between two ticks -- what the
    emulator node's parameter callback does -- adds no signature to the kernel and leaves no
    numba compilation to the callback (it took 120-210 ms there, a watchdog's timeout on a
    slow machine), and the ticks after it run the kernel."""
    switch = _fresh_python("""
import numpy as np
from numba.core import dispatcher
from stewart_emulator.core.model import Model
from stewart_emulator.core.emulator import Emulator
from stewart_emulator.core.effects import full_dynamics
em = Emulator(Model.load('config/models/mpi_reduced_fb5.yaml'), 500.0)
assert len(full_dynamics.step_kernel.signatures) == 1, full_dynamics.step_kernel.signatures
em.start(0.0)
for k in range(1, 11):
    em.advance_to(0.002 * k)
compiled = []
real = dispatcher.Dispatcher.compile
dispatcher.Dispatcher.compile = lambda self, sig: compiled.append(sig) or real(self, sig)
em.set_model(Model.load('config/models/mpi_full.yaml'))
for k in range(11, 61):
    em.advance_to(0.002 * k)
assert compiled == [], compiled
assert len(full_dynamics.step_kernel.signatures) == 1
""")
    assert switch.returncode == 0, switch.stderr


def test_a_numba_that_cannot_run_turns_the_compiled_paths_off_with_a_warning():
    """numba present but not importable (a version clash) is found on the first kernel call:
    a warning, that call runs the plain Python kernel, and from then on ``jit.COMPILED`` is
    False so the numpy and scipy paths are taken -- the same numbers either way."""
    broken = _fresh_python("""
import sys, warnings
import numpy as np
from stewart_emulator.core.effects import jit, rate_limit
assert jit.COMPILED
sys.modules['numba'] = None  # import numba now raises ImportError
rng = np.random.default_rng(1)
pos = np.cumsum(rng.standard_normal(400)) * 1e-3
vel, acc = np.gradient(pos, 1e-3), np.zeros(400)
with warnings.catch_warnings(record=True) as seen:
    warnings.simplefilter('always')
    first = rate_limit._rate_limit_column(pos, vel, acc, 1e-3, 0.5)
assert any('cannot be imported' in str(w.message) for w in seen), seen
assert jit.COMPILED is False
state = rate_limit.RateLimitState(0.5, 1e-3, pos[:1])
want = np.array([state.step(pos[i:i + 1], vel[i:i + 1], acc[i:i + 1])[0][0]
                 for i in range(400)])
assert np.allclose(first[0], want, rtol=0, atol=1e-15)
assert np.any(np.abs(first[0] - pos) > 1e-6)  # the limit was active
""")
    assert broken.returncode == 0, broken.stderr
