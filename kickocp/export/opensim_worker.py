"""The OpenSim side of the export, run as its own process: ``python opensim_worker.py``.

The ``opensim`` wheel bundles its own CasADi library under the same soname as the ``casadi``
wheel kickocp uses (libcasadi.so.3.7) but of another version, so the two cannot be loaded into
one process (either import order ends in an undefined-symbol ImportError, measured with
opensim 4.6 and casadi 3.8.2). Hence this file imports only the standard library and opensim,
never kickocp, and is run as a script: a JSON request on stdin, a JSON answer on stdout.

``python opensim_worker.py --serve`` answers one request per line of stdin until stdin closes (one
OpenSim process for every request of a kickocp process: kickocp/export/opensim.py). Every request
loads its model from its file, so nothing but the imported library is carried from one to the next.
"""

from __future__ import annotations

import json
import os
import sys

# Run as a script, its own folder comes first on sys.path, where kickocp/export/opensim.py would
# shadow the opensim package.
_HERE = os.path.dirname(os.path.abspath(__file__))
sys.path[:] = [p for p in sys.path if os.path.abspath(p or os.curdir) != _HERE]


def _vec(osim, v):
    return osim.Vec3(*map(float, v))


def build(spec: dict) -> dict:
    """Write the model described by ``spec`` (see kickocp/export/opensim.py) to ``spec['path']``."""
    import opensim as osim

    m = osim.Model()
    m.setName(spec["name"])
    m.set_credits(spec["credits"])
    m.setGravity(_vec(osim, spec["gravity"]))
    pelvis = osim.Body("pelvis", 0.0, osim.Vec3(0), osim.Inertia(0, 0, 0))
    m.addBody(pelvis)
    pelvis.attachGeometry(osim.Sphere(spec["pelvis_radius"]))
    m.addJoint(osim.WeldJoint("ground_pelvis", m.getGround(), osim.Vec3(0), _vec(osim, spec["world_orientation"]),
                              pelvis, osim.Vec3(0), osim.Vec3(0)))
    bodies = {"pelvis": pelvis}
    for seg in spec["segments"]:
        body = osim.Body(seg["name"], seg["mass"], _vec(osim, seg["com"]), osim.Inertia(*seg["inertia"]))
        m.addBody(body)
        bodies[seg["name"]] = body
        frame = osim.PhysicalOffsetFrame(f"{seg['name']}_geometry", body, osim.Transform())
        frame.set_translation(osim.Vec3(0, 0, -seg["length"] / 2))
        frame.set_orientation(_vec(osim, spec["cylinder_orientation"]))
        body.addComponent(frame)
        frame.attachGeometry(osim.Cylinder(seg["radius"], seg["length"] / 2))
    for j in spec["joints"]:
        frames = (bodies[j["parent"]], _vec(osim, j["parent_location"]), _vec(osim, j["orientation"]),
                  bodies[j["child"]], osim.Vec3(0), _vec(osim, j["orientation"]))
        if j["kind"] == "gimbal":
            joint = osim.CustomJoint(j["name"], *frames, _xyz_rotations(osim, j["coordinates"]))
        else:
            joint = (osim.BallJoint if j["kind"] == "ball" else osim.PinJoint)(j["name"], *frames)
        if j["kind"] != "gimbal":  # a CustomJoint's coordinates are named by its transform
            for i, name in enumerate(j["coordinates"]):
                joint.upd_coordinates(i).setName(name)
        m.addJoint(joint)
    for name, body, location in spec["markers"]:
        m.addMarker(osim.Marker(name, bodies[body], _vec(osim, location)))
    for a in spec["actuators"]:
        act = osim.CoordinateActuator(a["coordinate"])
        act.setName(a["name"])
        act.setOptimalForce(1.0)
        act.setMinControl(a["range"][0])
        act.setMaxControl(a["range"][1])
        m.addForce(act)
    m.finalizeFromProperties()
    for j in spec["joints"]:
        for name, (lo, hi), (value, speed) in zip(j["coordinates"], j["ranges"], j["defaults"]):
            coordinate = m.updCoordinateSet().get(name)
            coordinate.setRangeMin(lo)
            coordinate.setRangeMax(hi)
            coordinate.setDefaultValue(value)  # the kick's start: a forward simulation from the
            coordinate.setDefaultSpeedValue(speed)  # model's defaults starts where kickocp's does
    m.finalizeConnections()
    m.printToXML(spec["path"])
    return {"path": spec["path"]}


def _xyz_rotations(osim, names):
    """Three rotations about X, then the new Y, then the newer Z (each coordinate the angle,
    through the identity function), no translation."""
    transform = osim.SpatialTransform()
    for i, (name, axis) in enumerate(zip(names, ([1, 0, 0], [0, 1, 0], [0, 0, 1]))):
        rotation = transform.updTransformAxis(i)
        coordinates = osim.ArrayStr()
        coordinates.append(name)
        rotation.setCoordinateNames(coordinates)
        rotation.setAxis(_vec(osim, axis))
        rotation.set_function(osim.LinearFunction(1.0, 0.0))
    return transform


def _load(path):
    import opensim as osim

    model = osim.Model(path)
    state = model.initSystem()
    return osim, model, state


def _set(model, state, coordinates, speeds=None):
    cs = model.getCoordinateSet()
    for i, value in enumerate(coordinates):
        cs.get(i).setValue(state, float(value), False)
    if speeds is not None:
        for i, value in enumerate(speeds):
            cs.get(i).setSpeedValue(state, float(value))


def _vec3(v):
    return [v.get(i) for i in range(3)]


def _mat33(R):
    return [[R.get(i, k) for k in range(3)] for i in range(3)]


def inspect(request: dict) -> dict:
    """What OpenSim computes at each configuration: marker positions in ground, each body's
    rotation in ground and angular velocity, the mass properties and the mass matrix."""
    osim, model, state = _load(request["model"])
    matter = model.getMatterSubsystem()
    out = {"markers": {}, "rotation": {}, "omega": {}, "total_mass": [], "com": [], "mass_matrix": [],
           "coordinate_names": [model.getCoordinateSet().get(i).getName() for i in range(model.getNumCoordinates())]}
    speeds = request.get("speeds") or [None] * len(request["coordinates"])
    for coords, u in zip(request["coordinates"], speeds):
        _set(model, state, coords, u)
        model.realizeVelocity(state)
        for i in range(model.getMarkerSet().getSize()):
            marker = model.getMarkerSet().get(i)
            out["markers"].setdefault(marker.getName(), []).append(_vec3(marker.getLocationInGround(state)))
        for i in range(model.getBodySet().getSize()):
            body = model.getBodySet().get(i)
            out["rotation"].setdefault(body.getName(), []).append(_mat33(body.getTransformInGround(state).R()))
            out["omega"].setdefault(body.getName(), []).append(_vec3(body.getVelocityInGround(state).get(0)))
        out["total_mass"].append(model.getTotalMass(state))
        out["com"].append(_vec3(model.calcMassCenterPosition(state)))
        M = osim.Matrix()
        matter.calcM(state, M)
        out["mass_matrix"].append([[M.get(i, k) for k in range(M.ncol())] for i in range(M.nrow())])
    return out


def inverse_dynamics(request: dict) -> dict:
    """OpenSim's InverseDynamicsTool on the exported model and motion (no filtering)."""
    import opensim as osim

    model = osim.Model(request["model"])
    model.initSystem()
    tool = osim.InverseDynamicsTool()
    tool.setModel(model)
    tool.setCoordinatesFileName(request["kinematics"])
    tool.setLowpassCutoffFrequency(-1)
    tool.setStartTime(request["start"])
    tool.setEndTime(request["end"])
    tool.setResultsDir(request["out_dir"])
    tool.setOutputGenForceFileName("inverse_dynamics.sto")
    excluded = osim.ArrayStr()
    excluded.append("Actuators")  # the coordinate actuators carry no control here; ID finds the forces
    tool.setExcludedForces(excluded)
    if not tool.run():
        raise RuntimeError("InverseDynamicsTool failed")
    table = osim.TimeSeriesTable(os.path.join(request["out_dir"], "inverse_dynamics.sto"))
    labels = list(table.getColumnLabels())
    times = list(table.getIndependentColumn())
    data = [[table.getDependentColumn(label)[i] for label in labels] for i in range(len(times))]
    return {"labels": labels, "t": times, "forces": data}


def forward(request: dict) -> dict:
    """The model driven by the controls file (PrescribedController, piecewise linear in time),
    integrated by OpenSim's Manager from the given initial coordinates and speeds."""
    import opensim as osim

    model = osim.Model(request["model"])
    controls = osim.Storage(request["controls"])
    labels = controls.getColumnLabels()
    times = osim.ArrayDouble()
    controls.getTimeColumn(times)
    t = [times.get(i) for i in range(times.getSize())]
    controller = osim.PrescribedController()
    controller.setName("kickocp_controls")
    actuators = model.getActuators()
    for i in range(actuators.getSize()):
        actuator = actuators.get(i)
        column = osim.ArrayDouble()
        controls.getDataColumn(actuator.getName(), column)
        values = [column.get(k) for k in range(column.getSize())]
        controller.addActuator(actuator)
        function = osim.PiecewiseLinearFunction()
        for tk, value in zip(t, values):
            function.addPoint(tk, value)
        controller.prescribeControlForActuator(actuator.getName(), function)
    model.addController(controller)
    state = model.initSystem()
    _set(model, state, request["coordinates"], request["speeds"])
    state.setTime(t[0])
    manager = osim.Manager(model)
    manager.setIntegratorMethod(osim.Manager.IntegratorMethod_RungeKuttaMerson)
    manager.setIntegratorAccuracy(request["accuracy"])
    manager.initialize(state)
    state = manager.integrate(t[-1])
    cs = model.getCoordinateSet()
    return {"t": state.getTime(), "coordinates": [cs.get(i).getValue(state) for i in range(cs.getSize())],
            "speeds": [cs.get(i).getSpeedValue(state) for i in range(cs.getSize())],
            "labels": [labels.get(i) for i in range(labels.getSize())]}


COMMANDS = {"build": build, "inspect": inspect, "inverse_dynamics": inverse_dynamics, "forward": forward}


ANSWER = "@@kickocp-opensim-answer@@"  # OpenSim prints its own lines on stdout; the answer follows this


def _answer(request: dict) -> dict:
    os.chdir(request.pop("cwd", os.getcwd()))  # the caller's folder: its relative paths
    return COMMANDS[request.pop("command")](request)


def main() -> int:
    serve = "--serve" in sys.argv[1:]
    requests = (json.loads(line) for line in sys.stdin if line.strip()) if serve else iter([json.load(sys.stdin)])
    import opensim

    opensim.Logger.removeFileSink()  # else every call leaves an opensim.log in the working folder
    for request in requests:
        if not serve:
            answer = _answer(request)
        else:
            try:
                answer = _answer(request)
            except Exception as exc:  # the request's error, for its caller; the next request still runs
                answer = {"__error__": f"{type(exc).__name__}: {exc}"}
        sys.stdout.write("\n" + ANSWER + json.dumps(answer) + "\n")
        sys.stdout.flush()
    return 0


if __name__ == "__main__":
    sys.exit(main())
