"""The plugin's Python faces: its SWIG wrapper (genuine openmm.Force and openmm.Integrator
objects, typed report entry points) and, without it, OpenMM's public XmlSerializer."""

import copy
import os
import pickle
import subprocess
import sys
import textwrap

import numpy as np
import openmm
import openmm.app
import pytest

import openmm_granular as g
from openmm_granular.engine.law import plugin, plugin_api
from openmm_granular.engine.law.system import build_system
from openmm_granular.engine.reports import native_reads


@pytest.fixture(scope="module")
def wrapper():
    try:
        plugin.load()
    except plugin.PluginUnavailable as error:
        if os.environ.get("GRANULAR_REQUIRE_PLUGIN") == "1":
            pytest.fail(f"the Hertz plugin could not be built: {error}")
        pytest.skip(f"the Hertz plugin is unavailable here: {error}")
    face = plugin_api.face(plugin.load().parent)
    if face.name != "swig":
        if os.environ.get("GRANULAR_REQUIRE_PLUGIN") == "1":
            pytest.fail(f"the plugin's Python wrapper was not built: {face.why}")
        pytest.skip(f"the plugin's Python wrapper is not built here: {face.why}")
    return face.module


def test_the_wrapped_force_is_an_openmm_force(wrapper):
    force = plugin.plugin_force([0.5, 0.6, 0.7], K=2.0, alpha=2.0, periodic=True, skin=0.25,
                                threads=2, device=False)
    assert isinstance(force, openmm.Force) and isinstance(force, wrapper.HertzForce)
    assert (force.getName(), force.getNumParticles(), force.getK(), force.getAlpha()) == (
        "HertzContact", 3, 2.0, 2.0)
    system = openmm.System()
    for _ in range(3):
        system.addParticle(1.0)
    assert force.thisown
    system.addForce(force)  # the System owns it now, as with OpenMM's own forces
    assert not force.thisown
    held = system.getForce(0)
    assert type(held) is openmm.Force and wrapper.HertzForce.isinstance(held)
    assert wrapper.HertzForce.cast(held).getParticleRadius(2) == 0.7
    xml = openmm.XmlSerializer.serialize(system)
    restored = openmm.XmlSerializer.deserialize(xml)
    read = plugin.read_plugin_force(restored.getForce(0))
    assert read["radii"].tolist() == [0.5, 0.6, 0.7]
    assert (read["K"], read["alpha"], read["periodic"], read["skin"], read["threads"],
            read["device"]) == (2.0, 2.0, True, 0.25, 2, False)
    assert plugin.read_plugin_force(openmm.NonbondedForce()) is None
    assert not wrapper.HertzForce.isinstance(openmm.CMMotionRemover())
    with pytest.raises(ValueError, match="not a HertzForce"):
        wrapper.HertzForce.cast(openmm.CMMotionRemover())
    with pytest.raises(openmm.OpenMMException, match="radius"):
        wrapper.HertzForce().addParticle(-1.0)


def test_the_wrapped_integrator_runs_an_openmm_simulation(wrapper):
    packing = g.hexagonal(10, 4)
    system, topology = build_system(packing, contact_force="plugin")
    integrator = plugin.verlet_integrator(0.01, synchronous=True)
    assert isinstance(integrator, openmm.Integrator)
    assert isinstance(integrator, wrapper.GranularVerletIntegrator)
    simulation = openmm.app.Simulation(topology, system, integrator,
                                       openmm.Platform.getPlatformByName("Reference"))
    xyz = np.zeros((packing.n, 3))
    xyz[:, :2] = packing.positions
    simulation.context.setPositions(xyz)
    simulation.step(7)
    assert simulation.context.getState().getStepCount() == 7
    assert plugin.is_native_verlet(simulation.integrator, synchronous=True)
    assert not plugin.is_native_verlet(simulation.integrator, synchronous=False)
    # one that came back bare from the serializer is still the plugin's, cast
    bare = openmm.XmlSerializer.deserialize(openmm.XmlSerializer.serialize(integrator))
    assert type(bare) is openmm.Integrator and plugin.is_native_verlet(bare, synchronous=True)
    assert plugin.native_verlet(bare).getStepSize()._value == pytest.approx(0.01)
    assert plugin.native_verlet(simulation.context.getIntegrator()).getNumParticles() == packing.n
    # copies are whole objects of the plugin (the wrapper's __copy__ and __setstate__)
    for made in (copy.copy(integrator), copy.deepcopy(integrator),
                 pickle.loads(pickle.dumps(integrator))):
        assert isinstance(made, wrapper.GranularVerletIntegrator) and made.isSynchronous()
        assert plugin.is_native_verlet(made, synchronous=True) and made.thisown
    for made in (copy.deepcopy(system), pickle.loads(pickle.dumps(system))):
        assert plugin.read_plugin_force(made.getForce(0))["radii"].tolist() == list(packing.radii)
    force = plugin.plugin_force([0.5, 0.6], K=2.0)
    for made in (copy.copy(force), copy.deepcopy(force), pickle.loads(pickle.dumps(force))):
        assert (made.getK(), made.getParticleRadius(1), made.getName()) == (2.0, 0.6,
                                                                            "HertzContact")


def test_the_report_entry_points_check_their_arrays(wrapper):
    simulation = g.make_simulation(g.hexagonal(10, 4), dt=0.01, platform="Reference")
    verlet = plugin.native_verlet(simulation.integrator)
    assert verlet is not None and verlet.reportUnavailable() == ""
    n = simulation.system.getNumParticles()
    arrays = [np.empty((n, 2)) for _ in range(3)]
    values = np.empty(wrapper.REPORT_VALUES)
    verlet.readReport(True, *arrays, np.empty(n), values)
    assert values[1] == 0 and values[7] >= 0  # step 0; contacts counted
    with pytest.raises(ValueError, match="energy must hold 40 doubles"):
        verlet.readReport(True, *arrays, np.empty(n - 1), values)
    with pytest.raises(ValueError, match="float64"):
        verlet.readReport(False, *arrays[:2], np.empty((n, 2), np.float32), None, values)
    with pytest.raises(ValueError, match="C-contiguous"):
        verlet.readReport(False, *arrays[:2], np.empty((2, n)).T, None, values)
    with pytest.raises(ValueError, match="an energy array"):
        verlet.readReport(True, *arrays, None, values)
    with pytest.raises(ValueError, match="values must hold 6"):
        verlet.readCurrents(1.0, 1, np.empty(5))
    handle = verlet.sampleCurrents(1.0, 2, 3, 4)
    assert verlet.getSampleWidth(handle) == 10
    simulation.step(7)
    with pytest.raises(ValueError, match="whole rows"):
        verlet.take(handle, False, np.empty(15))
    rows = np.empty((5, 10))
    assert verlet.take(handle, False, rows) == 2 and rows[:2, -1].tolist() == [3.0, 6.0]
    with pytest.raises(openmm.OpenMMException, match="no sampler 7"):
        verlet.take(7, False, rows)


def test_without_the_wrapper_the_public_serializer_makes_the_same_objects(wrapper, monkeypatch):
    """The XmlFace (a plugin built without SWIG): the same force and integrator, read the
    same; reports go through a State, and the run's numbers do not change."""
    xml = plugin_api.XmlFace("built without SWIG (a test)")
    force = xml.force([0.5, 0.6], 1.0, 2.5, True, 0.3, 1, True)
    assert type(force) is openmm.Force and wrapper.HertzForce.isinstance(force)
    ours = plugin_api.SwigFace(wrapper)
    assert xml.read_force(force).keys() == ours.read_force(force).keys()
    for key, value in xml.read_force(force).items():
        np.testing.assert_array_equal(value, ours.read_force(force)[key], err_msg=key)
    wrapped = ours.force([0.5], 1.0, 2.5, False, 0.3, 1, True)
    assert xml.read_force(wrapped) is None  # not a bare Force: its XML is not looked at
    integrator = xml.verlet(0.01, True)
    assert type(integrator) is openmm.Integrator and xml.verlet_form(integrator) is True
    assert xml.verlet_form(ours.verlet(0.01, False)) is None  # not a bare Integrator
    assert xml.verlet_form(openmm.VerletIntegrator(0.01)) is None and xml.typed(integrator) is None
    with pytest.raises(RuntimeError, match="built without SWIG"):
        xml.device_kernels()
    packing = g.hexagonal(10, 4, mass_disorder=0.1, seed=1)

    def run():
        simulation = g.make_simulation(packing, dt=0.01, platform="Reference")
        g.set_velocities(simulation, g.impulse_velocities(packing, 0.5))
        simulation.step(50)
        return simulation, g.read_state(simulation)

    native, a = run()
    assert native_reads.host_reader(native) is not None
    monkeypatch.setitem(plugin._state, "face", xml)
    fallback, b = run()
    assert type(fallback.integrator) is openmm.Integrator
    assert type(fallback.system.getForce(0)) is openmm.Force
    assert native_reads.host_reader(fallback) is None  # reports through a State
    np.testing.assert_array_equal(a.positions, b.positions)
    np.testing.assert_array_equal(a.velocities, b.velocities)


def test_a_plugin_built_without_swig_runs_through_the_public_serializer(wrapper, tmp_path):
    """The plugin built with no SWIG to be found (an empty cache, this Python's folder off
    PATH): no wrapper beside it, the package says why, and a run still takes the plugin."""
    script = textwrap.dedent("""
        from openmm_granular.engine.law import nativebuild, plugin
        from openmm_granular.engine.reports import native_reads
        nativebuild.find_swig = lambda: None  # as where the swig package is not installed
        import openmm_granular as g
        folder = plugin.load().parent
        assert not (folder / "granularplugin.py").exists(), sorted(folder.iterdir())
        assert "built without SWIG" in plugin.status(), plugin.status()
        sim = g.make_simulation(g.hexagonal(6, 4), dt=0.01, platform="Reference")
        assert plugin.is_native_verlet(sim.integrator) and native_reads.host_reader(sim) is None
        assert plugin.read_plugin_force(sim.system.getForce(0))["radii"].shape == (24,)
        run = g.run_impulse(g.hexagonal(12, 4), 0.01, steps=20, interval=10)
        print("ok", run.parameters["contact_force"])
    """)
    env = dict(os.environ, GRANULAR_PLUGIN_CACHE=str(tmp_path),
               PATH="/usr/local/bin:/usr/bin:/bin", GRANULAR_CONTACT_FORCE="auto")
    done = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True,
                          text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    assert "ok plugin" in done.stdout
