#!/usr/bin/env python3
"""Reference dynamics from Pinocchio for feasible-model's tests.

Loads each test URDF (crates/model/tests/urdf/*.urdf and robots/*.urdf) in
Pinocchio, evaluates at fixed pseudo-random configurations

  * the mass matrix M (crba), the gravity vector g (computeGeneralizedGravity)
    and its derivative dg/dq (computeGeneralizedGravityDerivatives),
  * the Coriolis/centrifugal effort C(q, qd) qd = nonLinearEffects - g,
  * inverse dynamics (rnea) and forward dynamics (aba, or M^-1 (tau - nle) for
    robots with mimic joints),
  * the world pose of every link frame,

and writes JSON fixtures into crates/model/tests/fixtures/. CI never runs this
script; the Rust tests read the committed fixtures.

Conventions matched to feasible-model:
  * gravity (0, 0, -9.81), fixed base (no root joint);
  * values are keyed by joint name (Pinocchio orders joints depth-first with
    children sorted by name, feasible-model keeps document order);
  * continuous joints have a (cos, sin) configuration in Pinocchio: q maps to
    (cos q, sin q), velocities are the same;
  * mimic joints: the model is built with every moving joint independent and
    reduced by the mimic Jacobian G (q_full = G q + offset):
    M = G' M_full G, g = G' g_full, dg/dq = G' dg_full G, C qd = G' c_full(G qd), tau = G' rnea_full.
    Where Pinocchio's own mimic support (buildModelFromUrdf(..., mimic=True))
    runs, it is used as a cross-check and the largest difference is stored;
  * locking: `arm7_locked` is Pinocchio's buildReducedModel with both finger
    joints locked at 0.02 m, an independent reference for Robot::lock.

Usage: pip install pin numpy; python3 tools/pinocchio/generate.py
"""

import json
import math
import pathlib
import xml.etree.ElementTree as ET

import numpy as np
import pinocchio as pin

ROOT = pathlib.Path(__file__).resolve().parents[2]
CRATE = ROOT / "crates" / "model"
OUT = CRATE / "tests" / "fixtures"
SAMPLES = 5


def mimic_map(path):
    """follower -> (root leader, multiplier, offset), chains composed."""
    tree = ET.parse(path)
    direct = {}
    for j in tree.getroot().findall("joint"):
        m = j.find("mimic")
        if m is not None and j.get("type") != "fixed":
            direct[j.get("name")] = (
                m.get("joint"),
                float(m.get("multiplier", "1")),
                float(m.get("offset", "0")),
            )
    resolved = {}
    for f in direct:
        mult, off, cur = 1.0, 0.0, f
        while cur in direct:
            leader, m, o = direct[cur]
            off += mult * o
            mult *= m
            cur = leader
        resolved[f] = (cur, mult, off)
    return resolved


def sym(m):
    return np.triu(m) + np.triu(m, 1).T


def joint_info(model):
    """Per moving joint (Pinocchio order): name, idx_q, idx_v, nq."""
    out = []
    for i in range(1, model.njoints):
        j = model.joints[i]
        out.append((model.names[i], j.idx_q, j.idx_v, j.nq))
    return out


def sample_values(model, names_ind, rng, joints):
    q = {}
    for name, iq, iv, nq in joints:
        if name not in names_ind:
            continue
        if nq == 2:
            q[name] = rng.uniform(-math.pi, math.pi)
        else:
            lo, hi = model.lowerPositionLimit[iq], model.upperPositionLimit[iq]
            q[name] = rng.uniform(lo, hi)
    return q


def full_config(model, joints, qv, mimics):
    q = np.zeros(model.nq)
    for name, iq, iv, nq in joints:
        if name in mimics:
            leader, m, o = mimics[name]
            v = m * qv[leader] + o
        else:
            v = qv[name]
        if nq == 2:
            q[iq], q[iq + 1] = math.cos(v), math.sin(v)
        else:
            q[iq] = v
    return q


def link_poses(model, data, q):
    pin.framesForwardKinematics(model, data, q)
    poses = {}
    for fid, frame in enumerate(model.frames):
        if frame.type == pin.FrameType.BODY:
            m = data.oMf[fid]
            poses[frame.name] = {
                "translation": m.translation.tolist(),
                "rotation": m.rotation.tolist(),
            }
    return poses


def fixture_for(urdf, fname, lock=None):
    mimics = mimic_map(urdf)
    model = pin.buildModelFromUrdf(str(urdf))
    if lock:
        ids = [model.getJointId(j) for j in lock]
        qref = pin.neutral(model)
        for j, v in lock.items():
            qref[model.joints[model.getJointId(j)].idx_q] = v
        model = pin.buildReducedModel(model, ids, qref)
        mimics = {f: v for f, v in mimics.items() if f not in lock}
    data = model.createData()
    joints = joint_info(model)
    names_ind = [n for n, _, _, _ in joints if n not in mimics]
    nv, n = model.nv, len(names_ind)
    G = np.zeros((nv, n))
    for name, iq, iv, nq in joints:
        if name in mimics:
            leader, m, _ = mimics[name]
            G[iv, names_ind.index(leader)] = m
        else:
            G[iv, names_ind.index(name)] = 1.0

    mm_model = None
    if mimics:
        try:
            mm_model = pin.buildModelFromUrdf(str(urdf), mimic=True)
            mm_data = mm_model.createData()
            mm_joints = {
                mm_model.names[i]: mm_model.joints[i] for i in range(1, mm_model.njoints)
            }
        except Exception as exc:  # noqa: BLE001 - recorded, not fatal
            mm_model = None
            print(f"{fname}: pinocchio mimic=True unavailable: {exc}")
    crosscheck = 0.0

    rng = np.random.default_rng(sum(map(ord, fname)))
    samples = []
    for _ in range(SAMPLES):
        qv = sample_values(model, names_ind, rng, joints)
        qd = rng.normal(0.0, 1.0, n)
        qdd = rng.normal(0.0, 2.0, n)
        tau = rng.normal(0.0, 5.0, n)
        q = full_config(model, joints, qv, mimics)
        v, a = G @ qd, G @ qdd
        M = G.T @ sym(pin.crba(model, data, q)) @ G
        g = G.T @ pin.computeGeneralizedGravity(model, data, q)
        dg = G.T @ pin.computeGeneralizedGravityDerivatives(model, data, q) @ G
        nle = G.T @ pin.nonLinearEffects(model, data, q, v)
        c = nle - g
        tau_id = G.T @ pin.rnea(model, data, q, v, a)
        qdd_fd = np.linalg.solve(M, tau - nle)
        if not mimics:
            aba = pin.aba(model, data, q, qd, tau)
            assert np.allclose(aba, qdd_fd, rtol=1e-9, atol=1e-9), (fname, aba, qdd_fd)
            qdd_fd = aba
        if mm_model is not None:
            qm = np.zeros(mm_model.nq)
            for jn, jm in mm_joints.items():
                if jm.nq == 0:
                    continue
                val = qv[jn]
                if jm.nq == 2:
                    qm[jm.idx_q], qm[jm.idx_q + 1] = math.cos(val), math.sin(val)
                else:
                    qm[jm.idx_q] = val
            order = [names_ind.index(jn) for jn, jm in sorted(
                ((jn, jm) for jn, jm in mm_joints.items() if jm.nv > 0), key=lambda t: t[1].idx_v)]
            P = np.zeros((n, n))
            for row, col in enumerate(order):
                P[row, col] = 1.0
            Mm = sym(pin.crba(mm_model, mm_data, qm))
            gm = pin.computeGeneralizedGravity(mm_model, mm_data, qm)
            crosscheck = max(crosscheck, np.abs(Mm - P @ M @ P.T).max(), np.abs(gm - P @ g).max())
        pin.forwardKinematics(model, data, q)
        samples.append(
            {
                "q": [qv[k] for k in names_ind],
                "qd": qd.tolist(),
                "qdd": qdd.tolist(),
                "tau": tau.tolist(),
                "mass_matrix": M.tolist(),
                "gravity": g.tolist(),
                "gravity_jacobian": dg.tolist(),
                "coriolis": c.tolist(),
                "rnea": tau_id.tolist(),
                "aba": qdd_fd.tolist(),
                "link_poses": link_poses(model, data, q),
            }
        )
    fixture = {
        "urdf": str(urdf.relative_to(CRATE.parent.parent)),
        "generator": "tools/pinocchio/generate.py",
        "pinocchio_version": pin.__version__,
        "gravity": [0.0, 0.0, -9.81],
        "joint_names": names_ind,
        "mimic": {f: list(v) for f, v in mimics.items()},
        "lock": lock or {},
        "samples": samples,
    }
    if mm_model is not None:
        fixture["pinocchio_mimic_crosscheck_max_abs"] = crosscheck
        print(f"{fname}: pinocchio mimic=True vs reduced full model, max |diff| = {crosscheck:.3e}")
    return fixture


def main():
    OUT.mkdir(parents=True, exist_ok=True)
    files = sorted((CRATE / "tests" / "urdf").glob("*.urdf")) + sorted((ROOT / "robots").glob("*.urdf"))
    jobs = [(f, f.stem, None) for f in files]
    jobs.append((ROOT / "robots" / "arm7.urdf", "arm7_locked", {"finger_left": 0.02, "finger_right": 0.02}))
    for urdf, name, lock in jobs:
        fx = fixture_for(urdf, name, lock)
        path = OUT / f"{name}.json"
        path.write_text(json.dumps(fx, indent=1) + "\n")
        print(f"wrote {path.relative_to(ROOT)} ({len(fx['joint_names'])} dof)")


if __name__ == "__main__":
    main()
