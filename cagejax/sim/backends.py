"""Batched backends running :mod:`cagejax.sim.protocol` on the models of :func:`build_model`.

- ``mjx``: environments in chunks of at most ``chunk_size`` (≤ 256: a larger ``vmap`` can hang
  jaxlib's CPU Cholesky), the last chunk padded by repeating its last environment (results dropped).
  Each chunk is ``jax.vmap`` over ``mjx.Data`` and over the model fields that differ between
  candidates (a parameter that changes a size or a position); time runs in jitted blocks of
  ``block_steps`` steps (``jax.lax.scan``), so every test duration reuses one compiled function. With
  several local devices (GPUs, or CPU host devices via
  ``XLA_FLAGS=--xla_force_host_platform_device_count=N``) the environment axis is sharded over them
  (``jax.sharding``; the outcomes are the same on any layout). The
  model is a jit argument, not a constant: other solref / friction values hit the persistent
  compilation cache.
- ``mujoco``: classic MuJoCo through ``mujoco.rollout`` on ``threads`` threads, controls and
  external forces precomputed from the same protocol functions (numpy). On a CPU-only machine this is
  the faster backend (see bench/README.md).

Both return one outcome dict per environment (see :func:`cagejax.sim.protocol.outcome`) and call
``on_chunk(done, total, env_steps, seconds)`` after each chunk.
"""

from __future__ import annotations

import time
from typing import Callable

import numpy as np

from . import protocol
from .spec import VerifySpec

_JIT_CACHE: dict = {}


def import_mjx():
    """``mujoco.mjx``, imported without its probing output: it tries its optional Warp backend on
    import and prints "Failed to import warp" when Warp is absent, which cagejax never uses."""
    import contextlib
    import io
    with contextlib.redirect_stdout(io.StringIO()):
        from mujoco import mjx
    return mjx


def mjx_import_error() -> str | None:
    """Why MJX cannot be imported here (one line), or None when it can."""
    try:
        import_mjx()
    except ImportError as e:
        return f"{type(e).__name__}: {e}"
    return None


def _chunks(order: np.ndarray, size: int):
    for i in range(0, len(order), size):
        idx = order[i:i + size]
        pad = size - len(idx)
        yield idx, np.concatenate([idx, np.repeat(idx[-1:], pad)]) if pad else idx


def _sorted_by_duration(env):
    return np.argsort(env["t_end"], kind="stable")


def _layout(info) -> dict:
    return {"qpos_object": np.asarray(info["qpos_object"]), "qpos_anchor": np.asarray(info["qpos_anchor"]),
            "qvel_object": np.asarray(info["qvel_object"])}


def chunk_size_for(total: int, spec: VerifySpec) -> int:
    """Environments per chunk: ``spec.chunk_size``, or fewer (a multiple of 8) for a small batch."""
    return int(min(spec.chunk_size, max(8, -(-total // 8) * 8)))


# ----------------------------------------------------------------------------------------------- MJX
def _sharding(size: int):
    """The environment axis of a chunk split along a 1-D mesh of the local devices (the most that
    divide ``size``; as ``cagejax.cspace.clearance._sharding``), or None on one device. Each
    environment is simulated on its own, so outcomes do not depend on the layout."""
    import jax
    devices = jax.local_devices()
    n = max(k for k in range(1, len(devices) + 1) if size % k == 0)
    if n == 1:
        return None
    mesh = jax.sharding.Mesh(np.array(devices[:n]), ("envs",))
    return jax.sharding.NamedSharding(mesh, jax.sharding.PartitionSpec("envs"))


def _shard(tree, size: int, layout):
    """Put every leaf of ``tree`` whose leading axis is the chunk's (``size``) on ``layout``."""
    import jax
    if layout is None:
        return tree
    return jax.tree.map(lambda x: jax.device_put(x, layout) if getattr(x, "ndim", 0) >= 1 and x.shape[0] == size
                        else x, tree)


def _mjx_block_fn(treedef, var_pos: tuple, n_steps: int, layout_key, spec: VerifySpec, body_id: int):
    key = (treedef, var_pos, n_steps, layout_key, spec, body_id)
    if key in _JIT_CACHE:
        return _JIT_CACHE[key]
    import jax
    import jax.numpy as jnp
    mjx = import_mjx()

    layout = {k: np.asarray(v) for k, v in layout_key}

    def model_of(shared, var):
        leaves = list(shared)
        for k, pos in enumerate(var_pos):
            leaves[pos] = var[k]
        return jax.tree.unflatten(treedef, leaves)

    def block(shared, var, d, env, stats):
        def one(var_i, d_i):
            return mjx.step(model_of(shared, var_i), d_i)

        step = jax.vmap(one, in_axes=(0, 0))

        def body(carry, _):
            d, stats = carry
            ctrl, force = protocol.controls(d.time, env, spec, jnp)
            xfrc = d.xfrc_applied.at[:, body_id, :2].set(force.astype(d.xfrc_applied.dtype))
            d = d.replace(ctrl=ctrl.astype(d.ctrl.dtype), xfrc_applied=xfrc)
            d = step(var, d)
            stats = protocol.update(stats, d.time, d.qpos, d.qvel, env, layout, spec, jnp)
            return (d, stats), None

        (d, stats), _ = jax.lax.scan(body, (d, stats), None, length=n_steps)
        return d, stats

    fn = jax.jit(block)
    _JIT_CACHE[key] = fn
    return fn


def _numpy_fields(obj, path=""):
    import dataclasses
    if dataclasses.is_dataclass(obj):
        for f in dataclasses.fields(obj):
            yield from _numpy_fields(getattr(obj, f.name), f"{path}.{f.name}" if path else f.name)
    elif isinstance(obj, np.ndarray):
        yield path, obj


def _common_static(mx: list) -> list:
    """Make the static (numpy) fields of candidates' MJX models equal, so they share one treedef and
    one compiled function: bounding radii (``*rbound*``, used only to cull collision pairs) become
    their maximum over the candidates, which is conservative. Any other differing static field is an
    error (a structural change)."""
    ref = dict(_numpy_fields(mx[0]))
    fix = {}
    for m in mx[1:]:
        for path, arr in _numpy_fields(m):
            if arr.shape != ref[path].shape or not np.array_equal(arr, ref[path]):
                if "rbound" not in path or arr.shape != ref[path].shape:
                    raise ValueError(f"candidates differ in the static model field {path}")
                fix[path] = np.maximum(fix.get(path, ref[path]), arr)
    return [m.tree_replace(fix) for m in mx] if fix else mx


def run_mjx(mj_models: list, infos: list[dict], env: dict, spec: VerifySpec,
            on_chunk: Callable | None = None) -> list[dict]:
    """Outcomes of every environment with MJX (see the module docstring)."""
    import jax
    import jax.numpy as jnp
    mjx = import_mjx()

    mx = _common_static([mjx.put_model(m) for m in mj_models])
    flat = [jax.tree.flatten(m) for m in mx]
    treedef = flat[0][1]
    if any(t != treedef for _, t in flat):
        raise ValueError("candidates of one verification must share the model structure "
                         "(same object, hand family and counts)")
    leaves = [f[0] for f in flat]
    var_pos = tuple(i for i, leaf in enumerate(leaves[0])
                    if any(not np.array_equal(np.asarray(leaf), np.asarray(ls[i])) for ls in leaves[1:]))
    stacked = [jnp.stack([ls[i] for ls in leaves]) for i in var_pos]
    layout = _layout(infos[0])
    layout_key = tuple((k, tuple(np.ravel(v).tolist()) if v.ndim == 1 else tuple(map(tuple, v.tolist())))
                       for k, v in layout.items())
    fn = _mjx_block_fn(treedef, var_pos, spec.block_steps, layout_key, spec, infos[0]["object_body_id"])
    d0 = mjx.make_data(mx[0])
    total = len(env["model"])
    size = chunk_size_for(total, spec)
    out: list[dict | None] = [None] * total
    done = 0
    for real, idx in _chunks(_sorted_by_duration(env), size):
        t_start = time.perf_counter()
        e = {k: jnp.asarray(v[idx], jnp.float32) for k, v in env.items() if k not in ("model", "qpos0")}
        var = [s[env["model"][idx]] for s in stacked]
        qpos0 = jnp.asarray(env["qpos0"][idx], d0.qpos.dtype)
        d = jax.vmap(lambda q: d0.replace(qpos=q))(qpos0)
        stats = protocol.initial_stats(len(idx), jnp, jnp.float32)
        layout_sh = _sharding(len(idx))
        var, d, e, stats = _shard((var, d, e, stats), len(idx), layout_sh)
        shared = list(leaves[0])
        if layout_sh is not None:               # the common model fields: replicated on the mesh
            rep = jax.sharding.NamedSharding(layout_sh.mesh, jax.sharding.PartitionSpec())
            shared = [jax.device_put(x, rep) if isinstance(x, jax.Array) else x for x in shared]
        n_steps = int(np.ceil(env["t_end"][idx].max() / spec.dt - 1e-9))
        n_blocks = -(-n_steps // spec.block_steps)
        for _ in range(n_blocks):
            d, stats = fn(shared, var, d, e, stats)
        stats = jax.device_get(stats)
        rows = protocol.outcome(stats, spec, {k: v[idx] for k, v in env.items()})
        for j, i in enumerate(real):
            out[i] = rows[j]
        done += len(real)
        if on_chunk is not None:
            on_chunk(done, total, len(idx) * n_blocks * spec.block_steps, time.perf_counter() - t_start)
    return out


# --------------------------------------------------------------------------------------- classic
def run_mujoco(mj_models: list, infos: list[dict], env: dict, spec: VerifySpec,
               on_chunk: Callable | None = None) -> list[dict]:
    """Outcomes of every environment with classic MuJoCo (``mujoco.rollout``, ``spec.threads``)."""
    import mujoco
    from mujoco import rollout

    m0 = mj_models[0]
    state_spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    ctrl_spec = mujoco.mjtState.mjSTATE_CTRL | mujoco.mjtState.mjSTATE_XFRC_APPLIED
    nstate = mujoco.mj_stateSize(m0, state_spec)
    datas = [mujoco.MjData(m0) for _ in range(spec.threads)]
    # state layout: time, qpos, qvel, act, ...
    nq, nv, nbody, nu = m0.nq, m0.nv, m0.nbody, m0.nu
    body_id = infos[0]["object_body_id"]
    layout = _layout(infos[0])
    total = len(env["model"])
    size = chunk_size_for(total, spec)
    out: list[dict | None] = [None] * total
    done = 0
    scratch = mujoco.MjData(m0)
    with rollout.Rollout(nthread=spec.threads) as runner:
        for real, idx in _chunks(_sorted_by_duration(env), size):
            t_start = time.perf_counter()
            e = {k: v[idx] for k, v in env.items()}
            models = [mj_models[k] for k in e["model"]]
            n_steps = int(np.ceil(e["t_end"].max() / spec.dt - 1e-9))
            n_steps = -(-n_steps // spec.block_steps) * spec.block_steps     # as MJX: whole blocks
            init = np.zeros((len(idx), nstate))
            for j, k in enumerate(e["model"]):
                scratch_m = mj_models[k]
                dd = mujoco.MjData(scratch_m) if scratch_m is not m0 else scratch
                mujoco.mj_resetData(scratch_m, dd)
                dd.qpos[:] = e["qpos0"][j]
                mujoco.mj_getState(scratch_m, dd, init[j], state_spec)
            control = np.zeros((len(idx), n_steps, nu + 6 * nbody))
            for i in range(n_steps):
                t = np.full(len(idx), i * spec.dt)
                ctrl, force = protocol.controls(t, e, spec, np)
                control[:, i, :nu] = ctrl
                control[:, i, nu + 6 * body_id: nu + 6 * body_id + 2] = force
            state, _ = runner.rollout(models, datas, init, control, control_spec=ctrl_spec)
            stats = protocol.initial_stats(len(idx), np)
            for i in range(n_steps):
                s = state[:, i]
                stats = protocol.update(stats, s[:, 0], s[:, 1:1 + nq], s[:, 1 + nq:1 + nq + nv], e, layout, spec, np)
            rows = protocol.outcome(stats, spec, e)
            for j, i in enumerate(real):
                out[i] = rows[j]
            done += len(real)
            if on_chunk is not None:
                on_chunk(done, total, len(idx) * n_steps, time.perf_counter() - t_start)
    return out
