"""softac/Biped-v0 (softac.envs.biped): the model, eq. (8)'s observation, eq. (9)'s reward, the paper's
terminations, truncation at Tf, success and eq. (10)'s success rate, seeding, bad actions, exact resume."""
import json
import subprocess
import sys
import tomllib
import warnings
from fnmatch import fnmatch
from pathlib import Path

import gymnasium as gym
import mujoco
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import softac.envs
from softac.envs import biped, make_env
from softac.envs.biped import BipedEnv, OBSERVATION_LAYOUT as LAYOUT, success_rate

ROOT = Path(__file__).resolve().parents[1]
TS, TF = 0.025, 10.0  # the control period and the episode length the docstring states


def quat_wxyz(roll=0.0, pitch=0.0, yaw=0.0):
    """A quaternion from z-y-x Euler angles, by scipy (independent of biped.torso_euler)."""
    x, y, z, w = Rotation.from_euler("ZYX", [yaw, pitch, roll]).as_quat()
    return np.array([w, x, y, z])


def constructed(env, *, x=0.0, y=0.0, z=biped.STANDING_HEIGHT, roll=0.0, pitch=0.0, yaw=0.0, joints=None, qvel=None):
    """Put the unwrapped env into a chosen state (torso pose, joint angles, velocities); MuJoCo data recomputed."""
    qpos = env.init_qpos.copy()
    qpos[0:3], qpos[3:7] = (x, y, z), quat_wxyz(roll, pitch, yaw)
    if joints is not None:
        for name, angle in joints.items():
            qpos[env.model.joint(name).qposadr[0]] = angle
    env.set_state(qpos, np.zeros(env.model.nv) if qvel is None else np.asarray(qvel, float))


def standing_pd(obs):
    """A joint-space PD controller towards the neutral pose (8 N m/rad, 0.3 N m s/rad): it keeps the biped up."""
    angles = np.concatenate([obs[LAYOUT["theta_L"]], obs[LAYOUT["theta_R"]]])
    speeds = np.concatenate([obs[LAYOUT["theta_L_dot"]], obs[LAYOUT["theta_R_dot"]]])
    return np.clip(-(8.0 * angles + 0.3 * speeds) / biped.MAX_TORQUE, -1.0, 1.0)


@pytest.fixture
def env():
    env = BipedEnv()
    env.reset(seed=0)
    yield env
    env.close()


# ------------------------------------------------------------------ the model
def test_the_model_has_the_papers_torso_six_joints_and_motors_of_3_nm_per_unit_action(env):
    model, data = env.model, env.data
    assert 2 * model.geom("torso").size == pytest.approx([0.2, 0.24, 0.35])  # long (x), wide (y), high (z)
    assert [model.joint(i).name for i in range(1, model.njnt)] == list(biped.JOINTS)
    assert [model.actuator(i).name for i in range(model.nu)] == list(biped.JOINTS)
    assert model.body("torso").subtreemass[0] == pytest.approx(2.5)
    action = np.array([0.5, -0.25, 1.0, -1.0, 0.75, 0.0])
    env.step(action)
    joint_torques = np.array([data.qfrc_actuator[model.joint(name).dofadr[0]] for name in biped.JOINTS])
    np.testing.assert_allclose(joint_torques, biped.MAX_TORQUE * action)  # gear 3: torque = 3 N m x a
    assert joint_torques.max() == pytest.approx(3.0) and joint_torques.min() == pytest.approx(-3.0)
    # each joint alone turns the way its torque pushes (a lifted robot, so the floor does not interfere)
    for i, name in enumerate(biped.JOINTS):
        constructed(env, z=1.5)
        env.step(np.eye(6)[i])
        assert data.joint(name).qvel[0] > 0, name


@pytest.mark.parametrize("side", ["left", "right"])
def test_the_joint_signs_are_as_documented(env, side):
    data = env.data

    def x(body):
        return data.xpos[env.model.body(body).id][0]

    constructed(env, joints={f"{side}_hip": 0.3})  # + flexion: the thigh swings forward
    assert x(f"{side}_shin") > x(f"{side}_thigh") + 0.05
    constructed(env, joints={f"{side}_knee": 0.3})  # + flexion: the shin swings backward
    assert x(f"{side}_foot") < x(f"{side}_shin") - 0.05
    constructed(env, joints={f"{side}_ankle": 0.3})  # + dorsiflexion: the toes rise
    foot = env.model.geom(f"{side}_foot").id
    forward_axis = data.geom_xmat[foot].reshape(3, 3)[:, 0]
    assert forward_axis[2] > 0.25


def test_in_the_neutral_pose_the_soles_touch_the_floor_and_the_torso_com_is_at_the_standing_height(env):
    constructed(env)
    assert env.data.xipos[env.model.body("torso").id] == pytest.approx([0.0, 0.0, 0.625])
    for foot in ("left_foot", "right_foot"):
        geom = env.model.geom(foot)
        sole = env.data.geom_xpos[geom.id][2] - geom.size[2]
        assert abs(sole) < 1e-12


def test_import_softac_alone_registers_the_biped():
    code = 'import gymnasium, softac; print(type(gymnasium.make("softac/Biped-v0").unwrapped).__name__)'
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "BipedEnv"


def test_a_time_limit_shorter_than_tf_is_refused_since_no_episode_could_succeed():
    # a longer Tf without a matching max_episode_steps: the registered 400-step TimeLimit would cut every episode
    with pytest.raises(ValueError, match=r"TimeLimit of 400 steps .* Tf = 20 s \(800 steps\).*max_episode_steps=800"):
        make_env("softac/Biped-v0", episode_seconds=20.0)
    with pytest.raises(ValueError, match="TimeLimit of 399 steps"):
        make_env("softac/Biped-v0", max_episode_steps=399)  # one step short is enough to lose every success
    longer = make_env("softac/Biped-v0", episode_seconds=20.0, max_episode_steps=800)
    assert longer.unwrapped.max_episode_steps == longer.spec.max_episode_steps == 800
    shorter = make_env("softac/Biped-v0", episode_seconds=5.0)  # the biped truncates itself at its own Tf
    assert shorter.unwrapped.max_episode_steps == 200 < shorter.spec.max_episode_steps  # allowed: Tf comes first


def test_registration_spaces_and_the_observation_layout_of_eq_8():
    env = gym.make("softac/Biped-v0")
    assert env.spec.max_episode_steps == biped.MAX_EPISODE_STEPS == round(TF / TS) == 400
    assert isinstance(make_env("softac/Biped-v0").unwrapped, BipedEnv)
    base = env.unwrapped
    assert base.dt == pytest.approx(TS) and base.episode_seconds == TF
    assert env.action_space == gym.spaces.Box(-1.0, 1.0, (6,), np.float32)
    assert env.observation_space.shape == (31,)
    sizes = {"p": 2, "p_dot": 3, "phi": 3, "omega": 3, "theta_L": 3, "theta_L_dot": 3, "theta_R": 3,
             "theta_R_dot": 3, "a_prev": 6, "F": 2}  # eq. (8), counted
    assert list(LAYOUT) == list(sizes)  # eq. (8)'s order
    starts = [s.start for s in LAYOUT.values()]
    assert starts == list(np.cumsum([0] + list(sizes.values()))[:-1])  # contiguous, no gaps
    assert {name: s.stop - s.start for name, s in LAYOUT.items()} == sizes
    assert sum(sizes.values()) - sizes["F"] == 29  # the paper's count is eq. (8) without the contact forces
    obs, _ = env.reset(seed=0)
    assert obs.shape == (31,) and env.observation_space.contains(obs)


def test_importing_softac_envs_again_does_not_register_twice():
    # in a fresh process: a reload here would replace softac.envs's classes (UnknownEnvironment) under other tests
    code = ("import importlib, warnings, gymnasium as gym, softac.envs\n"
            "warnings.simplefilter('error')  # Gymnasium warns when an id is overridden\n"
            "importlib.reload(softac.envs)\n"
            "assert gym.spec('softac/Biped-v0').entry_point == 'softac.envs.biped:BipedEnv'\n")
    subprocess.run([sys.executable, "-c", code], check=True, capture_output=True)


def test_the_model_file_ships_with_the_package():
    package_data = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["package-data"]
    model = biped.MODEL_PATH.relative_to(Path(softac.envs.__file__).parent).as_posix()
    assert model == "assets/biped.xml"
    assert any(fnmatch(model, pattern) for pattern in package_data["softac.envs"])


# ------------------------------------------------------------------ eq. (8)
def test_each_observation_slice_is_the_quantity_it_names(env):
    model, data = env.model, env.data
    joints = {"left_hip": 0.3, "left_knee": 0.6, "left_ankle": -0.2, "right_hip": -0.1, "right_knee": 0.2,
              "right_ankle": 0.15}
    qvel = np.array([0.4, -0.2, 0.1, 0.5, -0.3, 0.2, 1.0, -2.0, 0.5, -0.7, 1.5, 0.3])
    constructed(env, x=0.7, y=0.3, z=0.58, roll=0.2, pitch=-0.3, yaw=0.4, joints=joints, qvel=qvel)
    obs = env._get_obs()
    torso = model.body("torso").id
    assert obs[LAYOUT["p"]] == pytest.approx([0.3, 0.58 - 0.625])
    assert obs[LAYOUT["p"]] == pytest.approx([data.xipos[torso][1], data.xipos[torso][2] - 0.625])  # the torso's COM
    velocity = np.zeros(6)  # [angular, linear], world orientation, at the body's centre of mass
    mujoco.mj_objectVelocity(model, data, mujoco.mjtObj.mjOBJ_BODY, torso, velocity, 0)
    assert obs[LAYOUT["p_dot"]] == pytest.approx(velocity[3:])
    assert obs[LAYOUT["phi"]] == pytest.approx([0.2, -0.3, 0.4])
    yaw, pitch, roll = Rotation.from_matrix(data.xmat[torso].reshape(3, 3)).as_euler("ZYX")
    assert obs[LAYOUT["phi"]] == pytest.approx([roll, pitch, yaw])
    assert obs[LAYOUT["omega"]] == pytest.approx(velocity[:3])
    assert not np.allclose(obs[LAYOUT["omega"]], qvel[3:6])  # named wrong answer: the body-frame angular velocity
    for side, names in (("L", biped.JOINTS[:3]), ("R", biped.JOINTS[3:])):
        assert obs[LAYOUT[f"theta_{side}"]] == pytest.approx([data.joint(n).qpos[0] for n in names])
        assert obs[LAYOUT[f"theta_{side}"]] == pytest.approx([joints[n] for n in names])
        assert obs[LAYOUT[f"theta_{side}_dot"]] == pytest.approx([data.joint(n).qvel[0] for n in names])
    assert obs[LAYOUT["theta_L_dot"]] == pytest.approx(qvel[6:9])
    assert np.all(obs[LAYOUT["a_prev"]] == 0)  # nothing applied yet after a reset
    action = np.array([0.1, -0.2, 0.3, -0.4, 0.5, -0.6], dtype=np.float32)
    obs, *_ = env.step(action)
    assert obs[LAYOUT["a_prev"]] == pytest.approx(action)


def test_the_contact_forces_are_each_foots_normal_force_in_units_of_the_robots_weight(env):
    model, data = env.model, env.data
    weight = 2.5 * 9.81
    # held upright by a PD controller until it rests: the two feet carry the whole weight, about half each
    obs, _ = env.reset(seed=1)
    for _ in range(200):
        obs, _, terminated, _, _ = env.step(standing_pd(obs))
        assert not terminated
    forces = obs[LAYOUT["F"]]
    assert forces.sum() == pytest.approx(1.0, abs=0.02)
    assert forces == pytest.approx([0.5, 0.5], abs=0.1)
    # MuJoCo's own account of the external (contact) force on each foot body: with flat feet, its z part is the
    # normal force
    mujoco.mj_rnePostConstraint(model, data)
    for side, foot in enumerate(("left_foot", "right_foot")):
        assert forces[side] * weight == pytest.approx(data.cfrc_ext[model.body(foot).id][5], rel=1e-6)
    # lifted off the floor: no force; the right foot lifted (hip flexed): only the left foot pushes
    constructed(env, z=1.0)
    assert np.all(env._get_obs()[LAYOUT["F"]] == 0)
    constructed(env, z=biped.STANDING_HEIGHT - 0.001, joints={"right_hip": 0.4, "right_ankle": -0.4})  # foot level
    left, right = env._get_obs()[LAYOUT["F"]]
    assert left > 0 and right == 0


# ------------------------------------------------------------------ eq. (9)
@pytest.mark.parametrize("y, z, vx", [(0.3, 0.66, 0.5), (-0.2, 0.64, -0.3), (0.0, 0.625, 0.0)])
def test_the_reward_on_constructed_states_is_eq_9_by_hand(env, y, z, vx):
    constructed(env, x=0.2, y=y, z=z, qvel=[vx] + [0.0] * 11)
    x_before = env.data.qpos[0]
    action = np.array([0.5, -1.0, 0.25, 0.0, 0.75, -0.5])
    obs, reward, _, _, info = env.step(action)
    x, p_y, p_z = env.data.qpos[0], env.data.qpos[1], env.data.qpos[2] - 0.625
    by_hand = (x - x_before) / TS - 3 * p_y ** 2 - 50 * p_z ** 2 + 25 * TS / TF - 0.02 * np.sum(action ** 2)
    assert reward == pytest.approx(by_hand, abs=1e-12)
    assert info["reward_time_bonus"] == pytest.approx(0.0625)  # 25 Ts / Tf, every step
    assert info["reward_torque_penalty"] == pytest.approx(-0.02 * 2.125)  # sum of a_i^2 = 2.125
    assert sum(v for k, v in info.items() if k.startswith("reward_")) == pytest.approx(reward, abs=1e-12)
    assert obs[LAYOUT["p"]] == pytest.approx([p_y, p_z])  # the reward's p_y, p_z are the observation's
    # named wrong answer: the torques in N m (3 a) would charge 9x as much
    assert info["reward_torque_penalty"] != pytest.approx(-0.02 * np.sum((3 * action) ** 2))


def test_the_forward_term_sums_to_the_distance_covered_over_ts(env):
    obs, _ = env.reset(seed=4)
    x0, forward = env.data.qpos[0], 0.0
    for _ in range(30):
        obs, _, terminated, _, info = env.step(standing_pd(obs) * 0.5 + np.array([0, 0, 0.4, 0, 0, 0.4]))
        forward += info["reward_forward_velocity"]
        if terminated:
            break
    assert forward * TS == pytest.approx(env.data.qpos[0] - x0, abs=1e-12)


# ------------------------------------------------------------------ terminations, truncation, success
CONDITIONS = {  # name: (a state just past the threshold, the same just inside it)
    "torso_low": (dict(z=0.099), dict(z=0.101)),
    "off_line": (dict(y=-1.01), dict(y=0.99)),
    "roll": (dict(roll=0.79), dict(roll=-0.78)),
    "pitch": (dict(pitch=-0.79), dict(pitch=0.78)),
    "yaw": (dict(yaw=0.79), dict(yaw=-0.78)),
}


@pytest.mark.parametrize("name", list(CONDITIONS))
def test_each_termination_fires_past_its_threshold_and_only_there(env, name):
    past, inside = CONDITIONS[name]
    constructed(env, **past)
    assert env.termination_reasons() == (name,)
    constructed(env, **inside)
    assert env.termination_reasons() == ()


@pytest.mark.parametrize("name, state", [("off_line", dict(y=1.3)), ("roll", dict(roll=1.0)),
                                         ("pitch", dict(pitch=1.0)), ("yaw", dict(yaw=-1.0))])
def test_a_step_into_a_terminal_state_terminates_and_says_why(env, name, state):
    constructed(env, z=0.7, **state)  # a little above the floor, so one step does not bounce it back
    _, _, terminated, truncated, info = env.step(np.zeros(6))
    assert terminated and not truncated and name in info["terminated_by"] and not info["success"]


def test_the_standing_pose_does_not_terminate_and_stands_for_some_steps_at_zero_action(env):
    constructed(env)
    assert env.termination_reasons() == ()
    lengths = []
    for seed in range(5):
        env.reset(seed=seed)
        for step in range(1, 401):
            _, _, terminated, truncated, info = env.step(np.zeros(6))
            if terminated or truncated:
                break
        lengths.append(step)
        assert step >= 20  # it tips over (noise upsets the equilibrium), but not at once
    assert np.mean(lengths) >= 30


def test_tf_truncates_and_does_not_terminate():
    env = gym.make("softac/Biped-v0")
    obs, _ = env.reset(seed=2)
    for step in range(1, 401):
        obs, _, terminated, truncated, info = env.step(standing_pd(obs))
        assert not terminated
        assert truncated == (step == 400)
        if truncated:
            break
    assert step == 400 and not info["success"]  # it stood for Tf but covered no distance
    base = env.unwrapped  # the environment itself truncates at Tf, not only Gymnasium's TimeLimit
    assert base._steps == 400
    short = BipedEnv(episode_seconds=0.25)
    short.reset(seed=0)
    flags = [short.step(np.zeros(6))[3] for _ in range(10)]
    assert flags == [False] * 9 + [True]


def test_success_needs_tf_without_termination_and_the_distance(env):
    def last_step(env, x):
        obs, _ = env.reset(seed=0)
        for _ in range(399):
            obs, _, terminated, truncated, info = env.step(standing_pd(obs))
            assert not (terminated or truncated or info["success"])
        env.set_state(env.data.qpos + np.eye(env.model.nq)[0] * x, env.data.qvel)  # move it along the line
        return env.step(standing_pd(obs))

    *_, terminated, truncated, info = last_step(env, 2.05)
    assert truncated and not terminated and info["success"] and info["x_position"] >= 2.0
    *_, info = last_step(env, 1.9)
    assert not info["success"]
    nearer = BipedEnv(success_distance=1.0)
    *_, info = last_step(nearer, 1.1)
    assert info["success"]

    def off_line_at_the_end(env):  # far enough, but the last step terminates
        obs, _ = env.reset(seed=0)
        for _ in range(399):
            obs, *_ = env.step(standing_pd(obs))
        env.set_state(env.data.qpos + np.eye(env.model.nq)[0] * 2.5 + np.eye(env.model.nq)[1] * 1.2, env.data.qvel)
        return env.step(standing_pd(obs))

    *_, terminated, truncated, info = off_line_at_the_end(env)
    assert terminated and truncated and not info["success"]


def test_success_rate_is_eq_10():
    assert success_rate([True, False, True, True]) == 75.0
    assert success_rate(np.array([False] * 9 + [True])) == 10.0
    with pytest.raises(ValueError, match="at least one episode"):
        success_rate([])
    with pytest.raises(ValueError, match="one bool per episode"):
        success_rate([True, 0.5])


# ------------------------------------------------------------------ seeding, bad actions, the checker
def rollout(env, seed, steps=40):
    obs, _ = env.reset(seed=seed)
    actions = np.random.default_rng(123).uniform(-1, 1, (steps, 6))
    observations, rewards = [obs], []
    for action in actions:
        obs, reward, terminated, truncated, _ = env.step(action)
        observations.append(obs)
        rewards.append(reward)
        if terminated or truncated:
            break
    return np.array(observations), np.array(rewards)


def test_a_seed_reproduces_a_rollout_and_different_seeds_differ():
    a, b = BipedEnv(), BipedEnv()
    obs_a, rew_a = rollout(a, seed=7)
    obs_b, rew_b = rollout(b, seed=7)
    np.testing.assert_array_equal(obs_a, obs_b)
    np.testing.assert_array_equal(rew_a, rew_b)
    obs_c, _ = rollout(b, seed=8)
    assert not np.allclose(obs_a[0], obs_c[0])


@pytest.mark.parametrize("action, message", [
    (np.zeros(5), r"shape \(6,\)"), (np.zeros((6, 1)), r"shape \(6,\)"), ([0.0] * 5 + [np.nan], "nan or inf"),
    ([0.0] * 5 + [np.inf], "nan or inf"), ([0.0] * 5 + [1.5], r"\[-1, 1\]"), (["a"] * 6, "6 numbers")])
def test_a_bad_action_raises_a_clear_error(env, action, message):
    before = env.data.qpos.copy()
    with pytest.raises(ValueError, match=message):
        env.step(action)
    np.testing.assert_array_equal(env.data.qpos, before)  # and the simulation did not move


def test_gymnasiums_env_checker_passes_with_no_warnings_but_the_unbounded_observation():
    from gymnasium.utils.env_checker import check_env

    env = gym.make("softac/Biped-v0")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        # the render check would open a window ("human"), which a headless machine cannot
        check_env(env.unwrapped, skip_render_check=True)
    messages = [str(w.message) for w in caught]
    # velocities have no physical bound, so the observation space is (-inf, inf), as in Gymnasium's own robots
    assert all("infinity" in m for m in messages), messages


# ------------------------------------------------------------------ exact resume and training
def test_a_checkpoint_mid_episode_resumes_the_same_observations_rewards_and_ends():
    from softac.checkpoint import capture_env, restore_env

    actions = np.random.default_rng(5).uniform(-0.3, 0.3, (15, 6))

    def steps(env, actions):
        out = []
        for action in actions:
            obs, reward, terminated, truncated, info = env.step(action)
            out.append((obs, reward, terminated, truncated, info["success"]))
        return out

    for make in (lambda: BipedEnv(episode_seconds=0.375, success_distance=1e-3),  # 15 steps
                 lambda: make_env("softac/Biped-v0", episode_seconds=0.375, max_episode_steps=15)):
        env = make()
        env.reset(seed=3)
        steps(env, actions[:7])
        saved, python_side = capture_env(env), env.unwrapped.resume_state()
        assert python_side["steps"] == 7 and json.loads(json.dumps(python_side)) == python_side  # JSON-able
        expected = steps(env, actions[7:])
        fresh = make()
        fresh.reset(seed=99)
        restore_env(fresh, saved)
        assert fresh.unwrapped.resume_state() == python_side
        got = steps(fresh, actions[7:])
        for (o1, r1, te1, tr1, s1), (o2, r2, te2, tr2, s2) in zip(expected, got):
            np.testing.assert_array_equal(o1, o2)
            assert (r1, te1, tr1, s1) == (r2, te2, tr2, s2)
        assert expected[-1][3]  # the episode's truncation at Tf is among the resumed steps
    with pytest.raises(ValueError, match="lacks"):
        BipedEnv().load_resume_state({"steps": 3})
    for steps in (-1, 401, 2.5, True):  # an episode of 400 steps has step counts 0..400 to resume from
        with pytest.raises(ValueError, match="steps must be"):
            BipedEnv().load_resume_state({"steps": steps, "previous_action": [0.0] * 6})


def test_sac_trains_a_few_hundred_steps_on_the_biped():
    from softac.sac import SACConfig
    from softac.train import Trainer

    trainer = Trainer("softac/Biped-v0", seed=0, config=SACConfig(hidden=(32, 32), batch_size=32, random_steps=100))
    for _ in range(300):
        trainer.step()
    assert trainer.learning and len(trainer.buffer) == 300
    assert trainer.agent.obs_dim == 31 and trainer.agent.act_dim == 6
    terminated = trainer.buffer.storage[:300, -2]
    assert int(terminated.sum()) == len(trainer.episode_returns) >= 3  # random actions fall within ~40 steps
    assert int(trainer.buffer.storage[:300, -1].sum()) == 0  # no episode reached Tf
    assert all(np.isfinite(trainer.episode_returns))
