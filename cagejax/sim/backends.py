"""Batched backends running :mod:`cagejax.sim.protocol` on the models of :func:`build_model`.

- ``mjx``: environments in chunks of at most ``chunk_size`` (≤ 256: a larger ``vmap`` can hang
  jaxlib's CPU Cholesky; for 3D models on a CPU at most :data:`CPU_CHUNK_3D`, where 256 hung too),
  the last chunk padded by repeating its last environment (results dropped).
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
    keys = ("qpos_object", "qpos_anchor", "qvel_object") if "qpos_anchor" in info else ("qpos_object", "qvel_object")
    keys += ("qpos_hand",) if "qpos_hand" in info else ()
    return {k: np.asarray(info[k]) for k in keys}


def _dimension(infos) -> int:
    return int(infos[0].get("dimension", 2))


CPU_CHUNK_3D = 128   # MJX chunk cap for 3D models on a CPU: a vmap of 256 hangs jaxlib's batched Cholesky there


def chunk_size_for(total: int, spec: VerifySpec, cap: int | None = None) -> int:
    """Environments per chunk: ``spec.chunk_size`` (at most ``cap``), or fewer (a multiple of 8) for a
    small batch."""
    size = spec.chunk_size if cap is None else min(spec.chunk_size, cap)
    return int(min(size, max(8, -(-total // 8) * 8)))


def soft_press_depth(mj_models: list, infos: list[dict], env: dict, final_qpos, spec: VerifySpec) -> np.ndarray:
    """``[B]`` how deep (m) the soft parts still press the object in the state after the recovery:
    the largest penetration ``-dist`` of a contact between a soft geom (``info["soft_geoms"]``) and an
    object geom (``info["object_geoms"]``), 0 where none touches (always for a hand without soft
    parts), NaN for a non-finite state. ``final_qpos[B, nq]`` is the
    protocol's ``final_qpos`` (:func:`cagejax.sim.protocol.initial_stats`); in 3D the hand base's
    pose is in ``final_qpos``, and its mocap target is put at the path's pose then
    (:func:`cagejax.sim.protocol.hand_pose_3d` at ``t_end``: at rest during the recovery). Positions only, so the same classic-MuJoCo collision measures both backends' states; a
    soft contact's normal force is ``k`` times its penetration (the linear foam model, docs/physics.md)."""
    import mujoco
    qpos = np.asarray(final_qpos, np.float64)
    n = len(qpos)
    out = np.zeros(n)
    dim = _dimension(infos)
    if dim == 3:
        hpos, hquat = protocol.hand_pose_3d(np.asarray(env["t_end"], np.float64), env, spec, np)
    cache: dict = {}
    for j in range(n):
        k = int(env["model"][j])
        m = mj_models[k]
        if k not in cache:
            def ids(names):
                return np.array([mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, g) for g in names], np.int64)
            cache[k] = (mujoco.MjData(m), ids(infos[k]["soft_geoms"]), ids(infos[k]["object_geoms"]))
        d, soft, obj = cache[k]
        if not len(soft):
            continue
        if not np.all(np.isfinite(qpos[j])):
            out[j] = np.nan
            continue
        d.qpos[:] = qpos[j]
        if dim == 3:
            d.mocap_pos[0], d.mocap_quat[0] = hpos[j], hquat[j]
        mujoco.mj_fwdPosition(m, d)
        g = d.contact.geom[:d.ncon]
        pair = (np.isin(g[:, 0], soft) & np.isin(g[:, 1], obj)) | (np.isin(g[:, 1], soft) & np.isin(g[:, 0], obj))
        out[j] = max(0.0, float(np.max(-d.contact.dist[:d.ncon][pair]))) if pair.any() else 0.0
    return out


# ----------------------------------------------------------------------------------------------- MJX
def mjx_unsupported_pairs(m) -> list[tuple[str, str, str, str]]:
    """Geom pairs of MjModel ``m`` that can touch (contype / conaffinity) but have no MJX collision
    function: ``(geom1, type1, geom2, type2)`` names. MJX (mujoco 3.x-4.x) collides spheres, capsules,
    boxes, planes, height fields and convex meshes with each other, but not cylinders or ellipsoids
    with boxes or meshes; the models of :mod:`cagejax.sim.model` / :mod:`cagejax.sim.model3d` use only
    supported types, so this is empty for them."""
    import mujoco
    import_mjx()                                  # quietly (it probes Warp on import)
    from mujoco.mjx._src import collision_driver
    from mujoco.mjx._src.types import GeomType
    out = []
    for i in range(m.ngeom):
        for j in range(i + 1, m.ngeom):
            if m.geom_bodyid[i] == m.geom_bodyid[j]:
                continue
            if not ((m.geom_contype[i] & m.geom_conaffinity[j]) or (m.geom_contype[j] & m.geom_conaffinity[i])):
                continue
            a, b = sorted((int(m.geom_type[i]), int(m.geom_type[j])))
            if not collision_driver.has_collision_fn(GeomType(a), GeomType(b)):
                name = (lambda g: mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g) or f"geom {g}")
                out.append((name(i), mujoco.mjtGeom(int(m.geom_type[i])).name[7:].lower(),
                            name(j), mujoco.mjtGeom(int(m.geom_type[j])).name[7:].lower()))
    return out


def check_mjx_pairs(mj_models: list) -> None:
    """Raise ValueError naming the first geom pair MJX cannot collide (see :func:`mjx_unsupported_pairs`)."""
    for m in {id(m): m for m in mj_models}.values():
        bad = mjx_unsupported_pairs(m)
        if bad:
            g1, t1, g2, t2 = bad[0]
            raise ValueError(f"MJX has no collision for the geom pair {g1} ({t1}) - {g2} ({t2})"
                             + (f" and {len(bad) - 1} more pairs" if len(bad) > 1 else "")
                             + ": use verify.backend mujoco, or capsules, boxes and convex meshes")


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


#: the VerifySpec fields the compiled MJX block reads (through :func:`cagejax.sim.protocol.inputs`
#: and :func:`~cagejax.sim.protocol.update`); everything else reaches it through the environments'
#: arrays, so specs that differ only elsewhere share one compiled function
STEP_FIELDS = ("dt", "unstable_speed", "close_time", "shake_frequency", "transport_time", "transport_turn",
               "transport_distance", "move_waypoints", "move_segment_time")


class StepSpec:
    """The :data:`STEP_FIELDS` of a :class:`VerifySpec`, hashable, for the traced step: reading any
    other field raises AttributeError (naming :data:`STEP_FIELDS`), so a protocol change that reads a
    new field in the step cannot silently share a compiled function across specs that differ there."""

    __slots__ = ("_values",)

    def __init__(self, spec: VerifySpec):
        object.__setattr__(self, "_values", tuple((f, getattr(spec, f)) for f in STEP_FIELDS))

    def __getattr__(self, name):
        for f, v in object.__getattribute__(self, "_values"):
            if f == name:
                return v
        raise AttributeError(f"the MJX step reads VerifySpec.{name}, which is not in "
                             f"cagejax.sim.backends.STEP_FIELDS (add it there: it keys the compiled function)")

    def __eq__(self, other):
        return isinstance(other, StepSpec) and self._values == other._values

    def __hash__(self):
        return hash(self._values)


def _mjx_block_fn(treedef, var_pos: tuple, n_steps: int, layout_key, spec: VerifySpec, body_id: int):
    """The jitted block of ``n_steps`` steps, cached in-process on what it depends on: the model's
    structure, the varying fields' positions, the layout, the object's body and the spec's
    :data:`STEP_FIELDS` (:class:`StepSpec`)."""
    spec = StepSpec(spec)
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
            inp = protocol.inputs(d.time, env, spec, jnp)
            force = inp["force"]
            xfrc = d.xfrc_applied.at[:, body_id, :force.shape[-1]].set(force.astype(d.xfrc_applied.dtype))
            d = d.replace(ctrl=inp["ctrl"].astype(d.ctrl.dtype), xfrc_applied=xfrc)
            if "mocap_pos" in inp:              # 3D: the hand base's target (one mocap body)
                d = d.replace(mocap_pos=inp["mocap_pos"][:, None, :].astype(d.mocap_pos.dtype),
                              mocap_quat=inp["mocap_quat"][:, None, :].astype(d.mocap_quat.dtype))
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

    check_mjx_pairs(mj_models)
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
    dim = _dimension(infos)
    fn = _mjx_block_fn(treedef, var_pos, spec.block_steps, layout_key, spec, infos[0]["object_body_id"])
    d0 = mjx.make_data(mx[0])
    total = len(env["model"])
    # 3D models on a CPU: at most CPU_CHUNK_3D a chunk (batch 256 deadlocked in jaxlib 0.10.2's CPU
    # Cholesky, its two-thread pool waiting on itself: bench/README.md)
    size = chunk_size_for(total, spec, CPU_CHUNK_3D if dim == 3 and jax.default_backend() == "cpu" else None)
    out: list[dict | None] = [None] * total
    done = 0
    for real, idx in _chunks(_sorted_by_duration(env), size):
        t_start = time.perf_counter()
        e = {k: jnp.asarray(v[idx], jnp.float32) for k, v in env.items() if k not in ("model", "qpos0")}
        var = [s[env["model"][idx]] for s in stacked]
        qpos0 = jnp.asarray(env["qpos0"][idx], d0.qpos.dtype)
        d = jax.vmap(lambda q: d0.replace(qpos=q))(qpos0)
        stats = protocol.initial_stats(len(idx), jnp, jnp.float32, dim, nq=mj_models[0].nq)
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
        e_host = {k: v[idx] for k, v in env.items()}
        depth = soft_press_depth(mj_models, infos, e_host, stats["final_qpos"], spec)
        rows = protocol.outcome(stats, spec, e_host, depth)
        for j, i in enumerate(real):
            out[i] = rows[j]
        done += len(real)
        if on_chunk is not None:
            on_chunk(done, total, len(idx) * n_blocks * spec.block_steps, time.perf_counter() - t_start)
    return out


# --------------------------------------------------------------------------------------- classic
def run_mujoco(mj_models: list, infos: list[dict], env: dict, spec: VerifySpec,
               on_chunk: Callable | None = None) -> list[dict]:
    """Outcomes of every environment with classic MuJoCo (``mujoco.rollout``, ``spec.threads``). The
    inputs of every step (controls, the force on the object, in 3D the pose of the hand base's mocap target) are
    precomputed from :func:`cagejax.sim.protocol.inputs` and passed as ``rollout``'s control."""
    import mujoco
    from mujoco import rollout

    m0 = mj_models[0]
    dim = _dimension(infos)
    state_spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    ctrl_spec = mujoco.mjtState.mjSTATE_CTRL | mujoco.mjtState.mjSTATE_XFRC_APPLIED
    if dim == 3:
        ctrl_spec |= mujoco.mjtState.mjSTATE_MOCAP_POS | mujoco.mjtState.mjSTATE_MOCAP_QUAT
    nstate = mujoco.mj_stateSize(m0, state_spec)
    datas = [mujoco.MjData(m0) for _ in range(spec.threads)]
    # state layout: time, qpos, qvel, act, ...
    nq, nv, nbody, nu, nmocap = m0.nq, m0.nv, m0.nbody, m0.nu, m0.nmocap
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
            ncontrol = mujoco.mj_stateSize(m0, ctrl_spec)      # ctrl, xfrc_applied[, mocap_pos, mocap_quat]
            control = np.zeros((len(idx), n_steps, ncontrol))
            mocap = nu + 6 * nbody
            for i in range(n_steps):
                t = np.full(len(idx), i * spec.dt)
                inp = protocol.inputs(t, e, spec, np)
                control[:, i, :nu] = inp["ctrl"]
                control[:, i, nu + 6 * body_id: nu + 6 * body_id + dim] = inp["force"]
                if dim == 3:                                    # one mocap body: the hand base's target
                    control[:, i, mocap:mocap + 3] = inp["mocap_pos"]
                    control[:, i, mocap + 3 * nmocap:mocap + 3 * nmocap + 4] = inp["mocap_quat"]
            state, _ = runner.rollout(models, datas, init, control, control_spec=ctrl_spec)
            stats = protocol.initial_stats(len(idx), np, None, dim, nq=nq)
            for i in range(n_steps):
                s = state[:, i]
                stats = protocol.update(stats, s[:, 0], s[:, 1:1 + nq], s[:, 1 + nq:1 + nq + nv], e, layout, spec, np)
            depth = soft_press_depth(mj_models, infos, e, stats["final_qpos"], spec)
            rows = protocol.outcome(stats, spec, e, depth)
            for j, i in enumerate(real):
                out[i] = rows[j]
            done += len(real)
            if on_chunk is not None:
                on_chunk(done, total, len(idx) * n_steps, time.perf_counter() - t_start)
    return out
