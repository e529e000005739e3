"""Resistive-force drag (envs/resistive_drag.py) against its closed form on one link."""

import gc

import mujoco
import numpy as np
import pytest

from visuomotor.envs.resistive_drag import ResistiveDrag, acting, attach

# One 2 m link centred on its joints: it slides in x and y and turns about z.
LINK = """
<mujoco>
  <option gravity="0 0 0" density="0" viscosity="0"/>
  <worldbody>
    <body name="link">
      <joint name="x" type="slide" axis="1 0 0"/>
      <joint name="y" type="slide" axis="0 1 0"/>
      <joint name="turn" type="hinge" axis="0 0 1"/>
      <geom type="capsule" fromto="-1 0 0 1 0 0" size="0.05"/>
    </body>
  </worldbody>
</mujoco>
"""
DRAG = ResistiveDrag(bodies=("link",), normal=30.0, tangent=3.0, length=2.0)


def _passive_force(model, heading, qvel):
    data = mujoco.MjData(model)
    data.qpos[2] = heading
    data.qvel[:] = qvel
    with acting(model):
        mujoco.mj_forward(model, data)
    return data.qfrc_passive.copy()


def test_drag_is_linear_and_larger_across_the_link_than_along_it():
    model = mujoco.MjModel.from_xml_string(LINK)
    attach(model, DRAG)
    L = DRAG.length
    along = _passive_force(model, 0.0, [0.5, 0.0, 0.0])
    across = _passive_force(model, 0.0, [0.0, 0.5, 0.0])
    turning = _passive_force(model, 0.0, [0.0, 0.0, 2.0])
    np.testing.assert_allclose(along, [-DRAG.tangent * L * 0.5, 0, 0], atol=1e-12)
    np.testing.assert_allclose(across, [0, -DRAG.normal * L * 0.5, 0], atol=1e-12)
    np.testing.assert_allclose(turning, [0, 0, -DRAG.normal * L**3 / 12 * 2.0], atol=1e-12)
    # Turned a quarter, the link lies along y: moving in x is now moving across it.
    np.testing.assert_allclose(_passive_force(model, np.pi / 2, [0.5, 0.0, 0.0]),
                               [-DRAG.normal * L * 0.5, 0, 0], atol=1e-9)
    np.testing.assert_allclose(_passive_force(model, 0.0, [1.0, 0.0, 0.0]), 2 * along,
                               atol=1e-12)


def test_other_models_feel_no_drag_and_collected_models_leave():
    from visuomotor.envs import resistive_drag

    attached = mujoco.MjModel.from_xml_string(LINK)
    attach(attached, DRAG)
    plain = mujoco.MjModel.from_xml_string(LINK)
    np.testing.assert_array_equal(_passive_force(plain, 0.3, [0.5, -0.2, 1.0]), 0.0)
    assert np.abs(_passive_force(attached, 0.3, [0.5, -0.2, 1.0])).max() > 1.0
    before = len(resistive_drag._ATTACHED)
    del attached
    gc.collect()
    assert len(resistive_drag._ATTACHED) == before - 1


def test_finite_differences_see_the_drag():
    """iLQG linearises with mjd_transitionFD: the callback must act inside it."""
    model = mujoco.MjModel.from_xml_string(LINK)
    attach(model, DRAG)
    data = mujoco.MjData(model)
    n = 2 * model.nv
    A = np.zeros((n, n))
    with acting(model):
        mujoco.mjd_transitionFD(model, data, 1e-6, True, A, None, None, None)
    mass = model.body_mass[1]
    dt = model.opt.timestep
    # d vx' / d vx = 1 - dt tangent L / m, d vy' / d vy = 1 - dt normal L / m
    assert A[3, 3] == pytest.approx(1 - dt * DRAG.tangent * DRAG.length / mass, rel=1e-4)
    assert A[4, 4] == pytest.approx(1 - dt * DRAG.normal * DRAG.length / mass, rel=1e-4)


def test_models_compile_after_a_drag_has_acted():
    model = mujoco.MjModel.from_xml_string(LINK)
    attach(model, DRAG)
    _passive_force(model, 0.0, [1.0, 0.0, 0.0])
    assert mujoco.get_mjcb_passive() is None
    mujoco.MjModel.from_xml_string(LINK)  # MuJoCo refuses while a Python callback is set


def test_bad_settings_are_refused_with_the_reason():
    with pytest.raises(ValueError, match="no body named 'fin'"):
        attach(mujoco.MjModel.from_xml_string(LINK),
               ResistiveDrag(bodies=("fin",), normal=1.0, tangent=1.0))
    with pytest.raises(ValueError, match=">= 0"):
        ResistiveDrag(bodies=("link",), normal=-1.0, tangent=1.0)


def test_the_swimmer_feels_the_classic_swimmers_linear_drag_and_no_mujoco_fluid():
    """The default swimmer: linear drag, 25x harder across a link than along it, 7.5 per
    second per unit of the links' mass (the classic swimmer's time constants)."""
    from visuomotor import envs

    agent = envs.make_agent(envs.make("swimmer"))
    assert agent.model.opt.density == 0.0 and agent.model.opt.viscosity == 0.0
    mass = sum(agent.model.body(b).mass[0] for b in ("head", "middle", "tail"))
    sideways, along = [], []
    for v in (0.1, 1.0):
        agent.set_state(np.zeros(5), np.array([0.0, v, 0.0, 0.0, 0.0]))  # straight, sideways
        sideways.append(-agent.data.qfrc_passive[1])
        agent.set_state(np.zeros(5), np.array([v, 0.0, 0.0, 0.0, 0.0]))  # along the body
        along.append(-agent.data.qfrc_passive[0])
    assert sideways[1] == pytest.approx(10 * sideways[0])  # linear in the speed
    assert along[1] == pytest.approx(10 * along[0])
    assert sideways[1] / mass == pytest.approx(7.5, rel=1e-4)  # per second, at 1 m/s
    assert sideways[1] / along[1] == pytest.approx(25.0)
    water = envs.make_agent(envs.make("swimmer", fluid="mujoco"))  # the old fluid, as an option
    assert water.model.opt.density == 1000.0
    with pytest.raises(ValueError, match="drag_bodies"):
        envs.make("peg2d", fluid="resistive")


def test_a_link_turning_about_its_end_feels_the_drag_along_its_whole_length():
    """Drag acts at the centre of mass, not the body's origin: a 2 m link hinged at
    one end, turning at w, is resisted by normal w s^2 integrated over s in [0, 2]."""
    model = mujoco.MjModel.from_xml_string(LINK.replace('fromto="-1 0 0 1 0 0"',
                                                        'fromto="0 0 0 -2 0 0"'))
    attach(model, DRAG)
    force = _passive_force(model, 0.0, [0.0, 0.0, 1.5])
    assert force[2] == pytest.approx(-DRAG.normal * 1.5 * DRAG.length**3 / 3)
    # the centre (x = -1) moves at 1.5 m/s toward -y: pushed back toward +y
    assert force[1] == pytest.approx(DRAG.normal * DRAG.length * 1.5)
