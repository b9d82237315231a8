#!/usr/bin/env python3
"""Independent cross-check of catland's generated dynamics against Pinocchio.

For each model this script

  1. exports it with `land urdf --model NAME` and loads the URDF into Pinocchio
     (gravity set to (0, -9.81, 0): URDF does not store gravity);
  2. maps catland's coordinates (SPEC §2: [x, y, theta, q1..qk] or [q1..qk]) to
     Pinocchio's q / v *by joint name*.  Pinocchio orders joints depth-first
     through the URDF tree, which differs from catland's file order.  A URDF
     "continuous" joint (used for the floating-base angle theta) is stored by
     Pinocchio as (cos, sin) in q and one entry in v; this is handled here;
  3. draws random states (revolute joints within their URDF limits, prismatic
     base coordinates in [-1, 1], continuous joints in [-pi, pi], velocities in
     [-3, 3]), evaluates them all with one `land dynamics --states FILE` call, and
     compares every quantity with Pinocchio:

       mass_matrix          crba (upper triangle, symmetrized)
       d_eom                -nonLinearEffects  (= -(C qd + G))
       point position       frame placement translation (x, y)
       point jacobian       computeFrameJacobian(LOCAL_WORLD_ALIGNED), rows 0-1
       point jdot_qd        getFrameClassicalAcceleration(LOCAL_WORLD_ALIGNED)
                            after forwardKinematics(q, v, 0)
       com position         centerOfMass
       com jacobian         jacobianCenterOfMass, rows 0-1
       com jdot_qd          centerOfMass(q, v, 0) -> data.acom[0]
       linear momentum      computeCentroidalMap rows 0-1
       angular momentum     computeCentroidalMap row 5 (z, about the COM)
       kinetic energy       computeKineticEnergy
       potential energy     computePotentialEnergy (sign/zero convention checked
                            against an explicit sum of m g y over all bodies)

     and, for cat7 with the tips rear_tip, front_tip and both (random states,
     random joint torques, random restitution in [0, 0.5]):

       dynamics --contacts --tau   qdd, lambda: forwardDynamics(q, v, tau, J, gamma)
                            with J the tips' LOCAL_WORLD_ALIGNED frame Jacobians
                            and gamma their classical acceleration at qdd = 0
       impact --contacts    qd_plus, contact impulses: impulseDynamics(q, v, J, e)
                            (states whose impact releases a pulling contact are
                            skipped: Pinocchio keeps every contact); land's
                            rotational residual (should be 0; shown but not
                            checked for a model with armature, which has no
                            body in land's in-joint impulse balance)

Error measure: for every entry, |ours - pinocchio| / max(1, |pinocchio|) (an
absolute error for entries of magnitude < 1, a relative one above); the script
prints the maximum over all entries and states per quantity and exits with
status 1 if any maximum exceeds --tol (default 1e-9), or 2 on a structural
mismatch (missing joint or frame, coordinate count) or a failing land call.

Convention (bodies welded to the world): in a fixed-root model (e.g.
pendulum2) the root and what is welded to it are part of the world.  Pinocchio
attaches their inertia to the universe joint and leaves it out of the COM, the
centroidal map and the potential energy; catland does the same (README,
"Conventions"), so Pinocchio's numbers are compared as they are.

Rotor inertia (`armature`, SPEC §5): URDF has no field for it.  `land urdf`
writes a non-zero one as Drake's `drake:rotor_inertia` (with
`drake:gear_ratio`) in a `<transmission>` per joint, which Pinocchio ignores;
this script reads those elements back from the same URDF and sets
Pinocchio's `model.armature` (one entry per velocity coordinate) to
rotor_inertia * gear_ratio**2, so crba, forwardDynamics and impulseDynamics
include it as catland's M-bar does.  Pinocchio 3 counts it in
computeKineticEnergy; for a Pinocchio that does not (checked against an
explicit sum over the bodies), 1/2 sum(armature v^2) is added.  A model
without armature has no such elements and is checked as before.

A model is a name compiled into land, or a path to a model file (`.ron`),
which is checked through land's interpreter (`--file PATH --interpreted`),
e.g. tests/models/cat7_armature.ron (cat7 with armature on every joint).

Usage (from the repository root):

    python3 tests/external/pinocchio_check.py                 # cat7 hopper3 pendulum2
    python3 tests/external/pinocchio_check.py hopper3 --states 200 --seed 7
    python3 tests/external/pinocchio_check.py tests/models/cat7_armature.ron
    LAND=/path/to/land python3 tests/external/pinocchio_check.py --interpreted
"""

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import xml.etree.ElementTree as ET

import numpy as np
import pinocchio as pin

GRAVITY = 9.81
DEFAULT_MODELS = ["cat7", "hopper3", "pendulum2"]
REPO_ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


class StructuralError(Exception):
    """The URDF and catland's output do not describe the same system, or land failed."""


# --------------------------------------------------------------------------- land


def run_land(land, args):
    """Run the land binary and return its stdout (raises on failure)."""
    proc = subprocess.run([land] + args, capture_output=True, text=True)
    if proc.returncode != 0:
        raise StructuralError(f"`{' '.join([land] + args)}` failed ({proc.returncode}):\n{proc.stderr}")
    return proc.stdout


def is_file(model):
    """A model given as a path to its file rather than by its compiled name."""
    return model.endswith(".ron")


def model_name(model):
    """The model's name: itself, or its file's stem."""
    return os.path.splitext(os.path.basename(model))[0] if is_file(model) else model


def model_args(model, interpreted):
    """land arguments selecting the generated model, or its file through the interpreter."""
    if is_file(model):
        return ["--file", model, "--interpreted"]
    if interpreted:
        return ["--file", os.path.join(REPO_ROOT, "models", f"{model}.ron"), "--interpreted"]
    return ["--model", model]


def source_args(model):
    """land arguments naming the model for `land urdf`."""
    return ["--file", model] if is_file(model) else ["--model", model]


DRAKE_NS = "http://drake.mit.edu"


def urdf_armature(urdf):
    """{joint: armature} from the URDF's transmissions: Drake's
    drake:rotor_inertia times drake:gear_ratio squared (ratio default 1).
    Joints without one are absent (armature 0)."""
    root = ET.fromstring(urdf)

    def value(actuator, tag):
        for name in (f"{{{DRAKE_NS}}}{tag}", f"drake:{tag}"):
            el = actuator.find(name)
            if el is not None:
                return float(el.attrib["value"])
        return None

    out = {}
    for tr in root.findall("transmission"):
        joint, actuator = tr.find("joint"), tr.find("actuator")
        if joint is None or actuator is None:
            continue
        rotor = value(actuator, "rotor_inertia")
        if rotor is None:
            continue
        ratio = value(actuator, "gear_ratio")
        ratio = 1.0 if ratio is None else ratio
        out[joint.attrib["name"]] = out.get(joint.attrib["name"], 0.0) + rotor * ratio * ratio
    return out


def load_pinocchio(land, model_ref):
    """The model's URDF in Pinocchio, gravity (0, -g, 0), with the armature
    the URDF carries set on model.armature; returns (model, data, {joint: armature})."""
    urdf = run_land(land, ["urdf"] + source_args(model_ref))
    model = pin.buildModelFromXML(urdf)
    model.gravity.linear = np.array([0.0, -GRAVITY, 0.0])
    armature = urdf_armature(urdf)
    arm = np.zeros(model.nv)
    for joint, a in armature.items():
        if not model.existJointName(joint):
            raise StructuralError(f"transmission for unknown joint `{joint}`")
        jid = model.getJointId(joint)
        if model.nvs[jid] != 1:
            raise StructuralError(f"armature on joint `{joint}` with nv = {model.nvs[jid]}")
        arm[model.idx_vs[jid]] = a
    model.armature = arm
    if not np.array_equal(np.asarray(model.armature), arm):
        raise StructuralError("could not set Pinocchio's model.armature")
    return model, model.createData(), armature


def land_dynamics(land, model, states, interpreted, extra=()):
    """Evaluate a list of (q, qd) states (catland order) with one land call."""
    with tempfile.NamedTemporaryFile("w", suffix=".jsonl", delete=False) as f:
        for q, qd in states:
            f.write(json.dumps({"q": list(map(float, q)), "qd": list(map(float, qd))}) + "\n")
        path = f.name
    try:
        out = run_land(land, ["dynamics"] + model_args(model, interpreted) + ["--states", path] + list(extra))
    finally:
        os.unlink(path)
    rows = [json.loads(line) for line in out.splitlines() if line.strip()]
    if len(rows) != len(states):
        raise StructuralError(f"land printed {len(rows)} results for {len(states)} states")
    return rows


# ------------------------------------------------------------ coordinate mapping


class CoordinateMap:
    """Map catland's coordinate vector onto Pinocchio's q (nq) and v (nv).

    coords[i] is the name of catland coordinate i, which is also the URDF joint
    name.  v_index[i] is the Pinocchio velocity index of that coordinate, so
    that v_pin[v_index] = qd_ours, M_ours = M_pin[ix_(v_index, v_index)],
    J_ours = J_pin[:, v_index].
    """

    def __init__(self, model, coords):
        self.model = model
        self.coords = list(coords)
        self.joint_ids, self.v_index, self.kind = [], [], []
        for name in self.coords:
            if not model.existJointName(name):
                raise StructuralError(f"coordinate `{name}` has no joint of that name in the URDF")
            jid = model.getJointId(name)
            if model.nvs[jid] != 1:
                raise StructuralError(f"joint `{name}` has nv = {model.nvs[jid]}, expected 1")
            short = model.joints[jid].shortname()
            if model.nqs[jid] == 2 and "RUB" in short:
                kind = "continuous"  # unbounded revolute: q = (cos, sin)
            elif model.nqs[jid] == 1 and "JointModelP" in short:
                kind = "prismatic"
            elif model.nqs[jid] == 1 and "JointModelR" in short:
                kind = "revolute"
            else:
                raise StructuralError(f"joint `{name}` has unsupported Pinocchio type {short}")
            self.joint_ids.append(jid)
            self.v_index.append(model.idx_vs[jid])
            self.kind.append(kind)
        # Every Pinocchio degree of freedom must belong to exactly one coordinate.
        if sorted(self.v_index) != list(range(model.nv)):
            unmapped = [model.names[j] for j in range(1, model.njoints) if j not in self.joint_ids]
            raise StructuralError(
                f"catland has {len(self.coords)} coordinates, Pinocchio nv = {model.nv}; "
                f"joints without a coordinate: {unmapped}"
            )
        self.v_index = np.array(self.v_index)

    def to_pinocchio(self, q, qd):
        """catland (q, qd) -> Pinocchio (q, v)."""
        qp = pin.neutral(self.model)
        vp = np.zeros(self.model.nv)
        for i, jid in enumerate(self.joint_ids):
            iq = self.model.idx_qs[jid]
            if self.kind[i] == "continuous":
                qp[iq], qp[iq + 1] = math.cos(q[i]), math.sin(q[i])
            else:
                qp[iq] = q[i]
        vp[self.v_index] = qd
        return qp, vp

    def sample(self, rng):
        """A random catland state (q within limits, |qd| <= 3)."""
        q = np.empty(len(self.coords))
        for i, jid in enumerate(self.joint_ids):
            iq = self.model.idx_qs[jid]
            lo, hi = self.model.lowerPositionLimit[iq], self.model.upperPositionLimit[iq]
            if self.kind[i] == "continuous":
                lo, hi = -math.pi, math.pi
            elif self.kind[i] == "prismatic":  # floating-base x, y
                lo, hi = max(lo, -1.0), min(hi, 1.0)
            q[i] = rng.uniform(lo, hi)
        qd = rng.uniform(-3.0, 3.0, len(self.coords))
        return q, qd


# ------------------------------------------------------------ Pinocchio reference


def pinocchio_reference(model, data, cmap, point_frames, q, qd):
    """All quantities of `land dynamics`, computed by Pinocchio, in catland order."""
    qp, vp = cmap.to_pinocchio(q, qd)
    a0 = np.zeros(model.nv)
    ix = cmap.v_index
    ref = {}

    # Mass matrix: crba fills the upper triangle only.
    M = pin.crba(model, data, qp)
    M = np.triu(M) + np.triu(M, 1).T
    ref["mass_matrix"] = M[np.ix_(ix, ix)]

    # d_eom = -(C qd + G).
    ref["d_eom"] = -pin.nonLinearEffects(model, data, qp, vp)[ix]

    # Point frames: world-aligned Jacobian, position, classical acceleration (qdd = 0).
    jac = {}
    for name, fid in point_frames.items():
        jac[name] = pin.computeFrameJacobian(model, data, qp, fid, pin.LOCAL_WORLD_ALIGNED)[:2, ix]
    pin.forwardKinematics(model, data, qp, vp, a0)
    pin.updateFramePlacements(model, data)
    for name, fid in point_frames.items():
        acc = pin.getFrameClassicalAcceleration(model, data, fid, pin.LOCAL_WORLD_ALIGNED)
        ref[f"point {name} position"] = data.oMf[fid].translation[:2].copy()
        ref[f"point {name} jacobian"] = jac[name]
        ref[f"point {name} jdot_qd"] = acc.linear[:2].copy()

    # COM of the moving bodies and the centroidal map (rows 0-1 linear, 5 angular z).
    ref["com jacobian"] = pin.jacobianCenterOfMass(model, data, qp)[:2, ix].copy()
    pin.centerOfMass(model, data, qp, vp, a0)
    ref["com position"] = data.com[0][:2].copy()
    ref["com jdot_qd"] = data.acom[0][:2].copy()
    Ag = pin.computeCentroidalMap(model, data, qp)
    ref["linear_momentum_rows"] = Ag[0:2, ix].copy()
    ref["angular_momentum_row"] = Ag[5, ix].copy()

    # Energies.  The potential energy is also summed by hand (m g y of every
    # moving body's COM) to pin down Pinocchio's sign and zero.  The kinetic
    # energy is summed by hand over the bodies too, to tell whether this
    # Pinocchio counts the armature (1/2 sum a v^2) in computeKineticEnergy.
    ke_pin = pin.computeKineticEnergy(model, data, qp, vp)
    ke_bodies = 0.5 * sum(
        float(data.v[j].vector @ model.inertias[j].matrix() @ data.v[j].vector) for j in range(1, model.njoints)
    )
    ke_armature = 0.5 * float(np.sum(np.asarray(model.armature) * vp * vp))
    tol_ke = 1e-12 * max(1.0, abs(ke_bodies + ke_armature))
    if abs(ke_pin - (ke_bodies + ke_armature)) <= tol_ke:
        ke = ke_pin
    elif abs(ke_pin - ke_bodies) <= tol_ke:
        ke = ke_pin + ke_armature  # a Pinocchio whose kinetic energy leaves the armature out
    else:
        raise StructuralError(f"computeKineticEnergy {ke_pin} is neither the bodies' {ke_bodies} nor with armature")
    ref["kinetic_energy"] = np.array([ke])
    pe_pin = pin.computePotentialEnergy(model, data, qp)
    pin.forwardKinematics(model, data, qp)
    pe_sum = sum(
        model.inertias[j].mass * GRAVITY * data.oMi[j].act(model.inertias[j].lever)[1]
        for j in range(1, model.njoints)
    )
    if abs(pe_pin - pe_sum) > 1e-12 * max(1.0, abs(pe_sum)):
        raise StructuralError(f"computePotentialEnergy {pe_pin} != sum m g y {pe_sum}: gravity convention?")
    ref["potential_energy"] = np.array([pe_pin])
    return ref


def ours(row, key):
    """Pick a quantity from one `land dynamics` JSON object, keyed like the reference."""
    if key.startswith("point "):
        _, name, field = key.split(" ")
        return np.array(row["points"][name][field], dtype=float)
    if key.startswith("com "):
        return np.array(row["com"][key.split(" ")[1]], dtype=float)
    return np.atleast_1d(np.array(row[key], dtype=float))


def rel_err(a, b):
    """max over entries of |a - b| / max(1, |b|), b the Pinocchio reference."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    if a.shape != b.shape:
        raise StructuralError(f"shape mismatch: ours {a.shape}, pinocchio {b.shape}")
    return float(np.max(np.abs(a - b) / np.maximum(1.0, np.abs(b)))) if a.size else 0.0


# ----------------------------------------------------------------------- driver


def check_model(name, args, rng):
    """Compare one model; return {quantity: max error} (and print a table)."""
    model, data, armature = load_pinocchio(args.land, name)

    # Coordinate names (and the point names) come from land itself.
    probe = json.loads(
        run_land(args.land, ["dynamics"] + model_args(name, args.interpreted) + ["--q", ",".join(["0"] * model.nv)])
    )
    cmap = CoordinateMap(model, probe["coordinates"])
    point_frames = {}
    for p in probe["points"]:
        if not model.existFrame(p, pin.FrameType.BODY):
            raise StructuralError(f"point `{p}` has no URDF link of that name")
        point_frames[p] = model.getFrameId(p, pin.FrameType.BODY)

    states = [cmap.sample(rng) for _ in range(args.states)]
    rows = land_dynamics(args.land, name, states, args.interpreted)

    errors = {}
    for (q, qd), row in zip(states, rows):
        if row["coordinates"] != cmap.coords:
            raise StructuralError(f"coordinate list changed: {row['coordinates']}")
        ref = pinocchio_reference(model, data, cmap, point_frames, q, qd)
        for key, val in ref.items():
            errors[key] = max(errors.get(key, 0.0), rel_err(ours(row, key), val))

    print(f"== {name}: {len(states)} states, coordinates {cmap.coords}")
    print(f"   pinocchio joint order: {[model.names[j] for j in range(1, model.njoints)]}")
    if armature:
        print(f"   armature (model.armature, from the URDF's drake:rotor_inertia): {armature}")
    for key, err in errors.items():
        flag = "ok" if err <= args.tol else "FAIL"
        print(f"   {key:<32s} {err:10.3e}  {flag}")
    return errors


# ------------------------------------------ contacts: Eq. (1) and impacts Eq. (3)

CAT7_TIPS = [["rear_tip"], ["front_tip"], ["rear_tip", "front_tip"]]
CONTACT_SETS = {"cat7": CAT7_TIPS, "cat7_armature": CAT7_TIPS}


def csv(v):
    return ",".join(repr(float(x)) for x in v)


def check_contacts(name, args, rng):
    """`land dynamics --contacts --tau` against pinocchio.forwardDynamics with the
    tips' Jacobians and drift, and `land impact` against pinocchio.impulseDynamics,
    for single and double contact at random states; return {quantity: max error}."""
    model, data, armature = load_pinocchio(args.land, name)
    probe = json.loads(
        run_land(args.land, ["dynamics"] + model_args(name, args.interpreted) + ["--q", ",".join(["0"] * model.nv)])
    )
    cmap = CoordinateMap(model, probe["coordinates"])
    ix = cmap.v_index
    joints = [c for c in cmap.coords if c not in ("x", "y", "theta")]
    errors, skipped = {}, 0
    # land's in-joint impulses (paper Eq. 4/8) balance the bodies only; the
    # armature has no body, so with one the rotational residual is not 0 and
    # is shown, not checked (it is not a Pinocchio quantity either).
    unchecked = {}

    def record(key, ours_val, ref):
        errors[key] = max(errors.get(key, 0.0), rel_err(ours_val, ref))

    def contact_terms(qp, vp, tips):
        """Stacked world-aligned tip Jacobians (Pinocchio v order) and drift J̇q̇."""
        fids = [model.getFrameId(t, pin.FrameType.BODY) for t in tips]
        J = np.vstack([pin.computeFrameJacobian(model, data, qp, f, pin.LOCAL_WORLD_ALIGNED)[:2] for f in fids])
        pin.forwardKinematics(model, data, qp, vp, np.zeros(model.nv))
        pin.updateFramePlacements(model, data)
        gamma = np.concatenate(
            [pin.getFrameClassicalAcceleration(model, data, f, pin.LOCAL_WORLD_ALIGNED).linear[:2] for f in fids]
        )
        return J, gamma

    for tips in CONTACT_SETS.get(model_name(name), []):
        label = "+".join(tips)
        states = [cmap.sample(rng) for _ in range(args.contact_states)]
        tau = rng.uniform(-1.0, 1.0, len(joints))
        # Eq. (1): one batch call with the same contacts and torques.
        rows = land_dynamics(
            args.land, name, states, args.interpreted, ["--contacts", ",".join(tips), "--tau", csv(tau)]
        )
        for (q, qd), row in zip(states, rows):
            qp, vp = cmap.to_pinocchio(q, qd)
            tau_p = np.zeros(model.nv)
            tau_p[ix[len(cmap.coords) - len(joints):]] = tau
            J, gamma = contact_terms(qp, vp, tips)
            ddq = pin.forwardDynamics(model, data, qp, vp, tau_p, J, gamma)
            lam = data.lambda_c.copy()
            record(f"{label} dynamics qdd", np.array(row["qdd"]), ddq[ix])
            for k, t in enumerate(tips):
                record(f"{label} dynamics lambda", np.array(row["lambda"][t]), lam[2 * k : 2 * k + 2])
        # Eq. (3): one call per state, falling so that the tips push.
        for q, qd in states:
            if "y" in cmap.coords:
                qd[cmap.coords.index("y")] = rng.uniform(-5.0, -3.0)
            e = float(rng.uniform(0.0, 0.5))
            out = json.loads(
                run_land(
                    args.land,
                    ["impact"]
                    + model_args(name, args.interpreted)
                    + ["--q", csv(q), "--qd-minus", csv(qd), "--contacts", ",".join(tips), "--restitution", repr(e)],
                )
            )
            if out["released"] or out["sliding"]:
                skipped += 1  # Pinocchio neither releases nor slides contacts
                continue
            qp, vp = cmap.to_pinocchio(q, qd)
            J, _ = contact_terms(qp, vp, tips)
            v_after = pin.impulseDynamics(model, data, qp, vp, J, e)
            imp = data.impulse_c.copy()
            record(f"{label} impact qd_plus", np.array(out["qd_plus"]), v_after[ix])
            for k, t in enumerate(tips):
                record(f"{label} impact impulse", np.array(out["contact_impulses"][t]), imp[2 * k : 2 * k + 2])
            # The rotors' impulses armature·Δq̇ are part of each joint's moment.
            residual = np.array([out["rotational_residual"]])
            record(f"{label} impact rotational_residual", residual, np.zeros(1))
    if errors:
        print(f"== {name} contacts: {args.contact_states} states per contact set ({skipped} impacts skipped: released or sliding)")
        for key, err in errors.items():
            flag = "ok" if err <= args.tol else "FAIL"
            print(f"   {key:<40s} {err:10.3e}  {flag}")
        for key, err in unchecked.items():
            print(f"   {key:<40s} {err:10.3e}  not checked: armature (no body in the in-joint balance)")
    return errors


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "models",
        nargs="*",
        default=DEFAULT_MODELS,
        help="model names, or paths to .ron model files (checked through the interpreter) (default: %(default)s)",
    )
    parser.add_argument(
        "--land",
        default=os.environ.get("LAND", os.path.join(REPO_ROOT, "target", "debug", "land")),
        help="land binary (default: $LAND or target/debug/land in the repo root)",
    )
    parser.add_argument("--states", type=int, default=50, help="random states per model (default 50)")
    parser.add_argument(
        "--contact-states", type=int, default=20, help="random states per contact set (default 20)"
    )
    parser.add_argument("--seed", type=int, default=20240601, help="random seed")
    parser.add_argument("--tol", type=float, default=1e-9, help="failure threshold (default 1e-9)")
    parser.add_argument("--interpreted", action="store_true", help="check land's interpreter instead")
    args = parser.parse_args()

    rng = np.random.default_rng(args.seed)
    print(f"pinocchio {pin.__version__}; error = max |ours - pin| / max(1, |pin|); tol {args.tol:g}")
    worst = {}
    try:
        for name in args.models:
            errors = check_model(name, args, rng)
            errors.update(check_contacts(name, args, rng))
            worst[name] = max(errors.values())
    except StructuralError as e:
        print(f"STRUCTURAL MISMATCH: {e}", file=sys.stderr)
        return 2
    failed = [m for m, e in worst.items() if e > args.tol]
    print("FAILED: " + ", ".join(failed) if failed else "all quantities agree")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
