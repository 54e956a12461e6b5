"""OpenSim Moco runs and OpenSim muscle cross-checks; run as a separate process.

Imports only opensim, numpy and the standard library (opensim and casadi cannot share a
process). ``python moco_worker.py < request.json``; the request's ``mode``:

``inverse``
    MocoInverse (MocoCasADiSolver, Hermite-Simpson) on ``model`` with the kinematics in
    ``coordinates`` (6 Hz low-pass as the paper), ``external_loads``, ``t0``-``t1``,
    ``mesh_interval``; model operators: joints in ``weld_joints`` welded, muscles replaced
    by DeGrooteFregly2016Muscle, optional ``ignore_passive``, tendon compliance dynamics
    ``tendon_dynamics`` ("implicit"), muscles not in ``keep_muscles`` (if given) removed,
    ``reserves`` {coordinate: optimal force} added as CoordinateActuators,
    ``control_weights`` {actuator path or name: weight} set on the effort goal,
    ``aux_derivatives`` (bool) whether implicit auxiliary derivatives are penalised,
    ``tolerance`` for convergence and constraints. Writes ``out_dir/solution.sto`` and
    reports objective (and its terms), iterations, solver duration, status, the muscle
    properties after replacement (including the time constants), and the control bounds.
``activation_check``
    Evaluates OpenSim's DeGrooteFregly2016Muscle activation derivative for muscles with
    different time constants in one process (see ``../shared/README.md``: OpenSim 4.6
    keeps them in function-local statics, so the first muscle evaluated fixes them).

Bad input exits with status 2 and a ``MSKBENCH-ERROR:`` line naming the item.
"""

import json
import os
import sys
import time

ERROR_PREFIX = "MSKBENCH-ERROR: "


def fail(message: str) -> None:
    sys.stderr.write(ERROR_PREFIX + " ".join(message.split()) + "\n")
    sys.exit(2)


def activation_check(osim, req):
    out = []
    model = osim.Model()
    muscles = []
    for i, (tau_a, tau_d) in enumerate(req["time_constants"]):
        body = osim.Body(f"body{i}", 1.0, osim.Vec3(0), osim.Inertia(1))
        model.addBody(body)
        joint = osim.SliderJoint(f"slider{i}", model.getGround(), body)
        model.addJoint(joint)
        m = osim.DeGrooteFregly2016Muscle()
        m.setName(f"muscle{i}")
        m.set_max_isometric_force(100.0)
        m.set_optimal_fiber_length(0.1)
        m.set_tendon_slack_length(0.2)
        m.set_activation_time_constant(tau_a)
        m.set_deactivation_time_constant(tau_d)
        m.addNewPathPoint("origin", model.getGround(), osim.Vec3(0))
        m.addNewPathPoint("insertion", body, osim.Vec3(0))
        model.addForce(m)
        muscles.append(m)
    controller = osim.PrescribedController()
    for m in muscles:
        controller.addActuator(m)
        controller.prescribeControlForActuator(m.getName(), osim.Constant(req["excitation"]))
    model.addController(controller)
    state = model.initSystem()
    for i, m in enumerate(muscles):
        model.getCoordinateSet().get(i).setValue(state, 0.3)
        m.setActivation(state, req["activation"])
    model.realizeAcceleration(state)
    for (tau_a, tau_d), m in zip(req["time_constants"], muscles):
        out.append({"tau_activation": tau_a, "tau_deactivation": tau_d,
                    "activation_derivative": m.getStateVariableDerivativeValue(state, "activation")})
    return {"muscles": out, "activation": req["activation"], "excitation": req["excitation"]}


def inverse(osim, req):
    out_dir = req["out_dir"]
    os.makedirs(out_dir, exist_ok=True)
    try:
        base = osim.Model(req["model"])
        base.initSystem()
    except Exception as exc:
        fail(f"model {req['model']} could not be loaded by OpenSim: {str(exc)[:400]}")
    keep = req.get("keep_muscles")
    if keep:
        names = [base.getMuscles().get(i).getName() for i in range(base.getMuscles().getSize())]
        missing = [m for m in keep if m not in names]
        if missing:
            fail(f"muscles {missing} are not in model {req['model']}")
        fs = base.updForceSet()
        for name in names:
            if name not in keep:
                fs.remove(fs.getIndex(name))
    coords = [base.getCoordinateSet().get(i).getName() for i in range(base.getCoordinateSet().getSize())]
    for c, opt in (req.get("reserves") or {}).items():
        if c not in coords:
            fail(f"reserve coordinate {c!r} is not in model {req['model']}")
        act = osim.CoordinateActuator(c)
        act.setName(f"mskbench_reserve_{c}")
        act.setOptimalForce(float(opt))
        act.setMinControl(-1.0)
        act.setMaxControl(1.0)
        base.addForce(act)
    base.finalizeConnections()
    processor = osim.ModelProcessor(base)
    if req.get("weld_joints"):
        welds = osim.StdVectorString()
        for j in req["weld_joints"]:
            welds.append(j)
        processor.append(osim.ModOpReplaceJointsWithWelds(welds))
    processor.append(osim.ModOpReplaceMusclesWithDeGrooteFregly2016())
    if req.get("ignore_passive"):
        processor.append(osim.ModOpIgnorePassiveFiberForcesDGF())
    if req.get("tendon_dynamics"):
        processor.append(osim.ModOpTendonComplianceDynamicsModeDGF(req["tendon_dynamics"]))
    processor.append(osim.ModOpAddExternalLoads(req["external_loads"]))
    model = processor.process()
    model.initSystem()
    taus = set()
    props = {}
    for i in range(model.getMuscles().getSize()):
        m = osim.DeGrooteFregly2016Muscle.safeDownCast(model.getMuscles().get(i))
        taus.add((m.get_activation_time_constant(), m.get_deactivation_time_constant()))
        props[m.getName()] = {
            "max_isometric_force": m.getMaxIsometricForce(), "optimal_fiber_length": m.getOptimalFiberLength(),
            "tendon_slack_length": m.getTendonSlackLength(),
            "pennation_angle_at_optimal": m.getPennationAngleAtOptimalFiberLength(),
            "max_contraction_velocity": m.getMaxContractionVelocity(),
            "tendon_strain_at_one_norm_force": m.get_tendon_strain_at_one_norm_force(),
            "fiber_damping": m.get_fiber_damping(), "min_control": m.getMinControl(),
            "max_control": m.getMaxControl(),
            "tau_activation": m.get_activation_time_constant(),
            "tau_deactivation": m.get_deactivation_time_constant(),
            "ignore_passive_fiber_force": m.get_ignore_passive_fiber_force(),
            "ignore_tendon_compliance": m.get_ignore_tendon_compliance()}
    # Workaround for OpenSim 4.6's activation-dynamics defect (time constants kept in
    # function-local statics): only run when every muscle shares one pair.
    if len(taus) > 1:
        fail(f"muscles of {req['model']} have different activation/deactivation time constants "
             f"{sorted(taus)}; OpenSim 4.6 DeGrooteFregly2016Muscle would apply the first "
             f"muscle's to all (see the activation cross-check); give them one pair")
    inv = osim.MocoInverse()
    inv.setModel(osim.ModelProcessor(model))
    table = osim.TableProcessor(req["coordinates"])
    table.append(osim.TabOpLowPassFilter(float(req.get("lowpass_hz", 6.0))))
    inv.setKinematics(table)
    inv.set_initial_time(float(req["t0"]))
    inv.set_final_time(float(req["t1"]))
    inv.set_mesh_interval(float(req["mesh_interval"]))
    inv.set_kinematics_allow_extra_columns(True)
    inv.set_constraint_tolerance(float(req.get("tolerance", 1e-4)))
    inv.set_convergence_tolerance(float(req.get("tolerance", 1e-4)))
    study = inv.initialize()
    problem = study.updProblem()
    weights = req.get("control_weights") or {}
    if weights:
        effort = osim.MocoControlGoal.safeDownCast(problem.updGoal("excitation_effort"))
        for path, w in weights.items():
            if not path.startswith("/"):
                path = f"/forceset/{path}"
            effort.setWeightForControl(path, float(w))
    solver = osim.MocoCasADiSolver.safeDownCast(study.updSolver())
    if "aux_derivatives" in req:
        solver.set_minimize_implicit_auxiliary_derivatives(bool(req["aux_derivatives"]))
    solver.resetProblem(problem)
    settings = {"transcription_scheme": solver.get_transcription_scheme(),
                "num_mesh_intervals": solver.get_num_mesh_intervals(),
                "minimize_implicit_auxiliary_derivatives": bool(solver.get_minimize_implicit_auxiliary_derivatives()),
                "implicit_auxiliary_derivatives_weight": solver.get_implicit_auxiliary_derivatives_weight(),
                "optim_solver": solver.get_optim_solver()}
    wall = time.perf_counter()
    cpu = time.process_time()
    solution = study.solve()
    wall = time.perf_counter() - wall
    cpu = time.process_time() - cpu
    path = os.path.join(out_dir, "solution.sto")
    solution.unseal()
    solution.write(path)
    terms = {}
    for i in range(solution.getNumObjectiveTerms()) if hasattr(solution, "getNumObjectiveTerms") else []:
        terms[solution.getObjectiveTermNames()[i]] = solution.getObjectiveTermByIndex(i)
    return {"solution": path, "success": bool(solution.success()), "status": solution.getStatus(),
            "objective": solution.getObjective(), "objective_terms": terms,
            "iterations": solution.getNumIterations(), "solver_duration_s": solution.getSolverDuration(),
            "wall_s": wall, "cpu_s": cpu, "muscles": props, "settings": settings,
            "controls": [solution.getControlNames()[i] for i in range(len(solution.getControlNames()))],
            "opensim_version": osim.GetVersion() if hasattr(osim, "GetVersion") else ""}


def main() -> int:
    import opensim as osim

    # no opensim.log: OpenSim's tools change into the model's directory, and its default log
    # file would land there (a model directory may be read-only or under version control)
    osim.Logger.removeFileSink()

    req = json.load(sys.stdin)
    mode = req.get("mode")
    if mode == "activation_check":
        reply = activation_check(osim, req)
    elif mode == "inverse":
        reply = inverse(osim, req)
    else:
        fail(f"unknown mode {mode!r}; valid: inverse, activation_check")
    json.dump(reply, sys.stdout)
    return 0


if __name__ == "__main__":
    sys.exit(main())
