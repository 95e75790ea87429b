"""The PettingZoo and Gymnasium environments (sim_bridge.env): the libraries' own API
checks, seeding, no truth in what the agents see, refusals, the baselines reproducing the
runners exactly, the window, deaths and rewards."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("pettingzoo")
pytest.importorskip("gymnasium")

import gymnasium  # noqa: E402
from gymnasium.utils.env_checker import check_env  # noqa: E402
from pettingzoo.test import api_test, parallel_api_test, parallel_seed_test, seed_test  # noqa: E402

from sim_bridge import env as search_env  # noqa: E402
from sim_bridge.run_batch import make_run  # noqa: E402
from sim_bridge.direct_run import DirectRun  # noqa: E402
from sim_bridge.networked_run import NetworkedRun  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
METRICS = ("found", "true", "false", "uncertainty", "alive")
NO_THREATS = dict(M=0, T_f=40)  # nothing kills: a UAV flown straight reaches the edge


def masked_random(rng, obs):
    """A uniformly random viable move per live agent, from its observation alone."""
    return {a: int(rng.choice(np.flatnonzero(o["action_mask"]))) for a, o in obs.items()
            if o["action_mask"].any()}


def play(par, seed, actions_seed=0):
    """Observations, rewards, terminations, truncations and infos of one episode under
    masked random moves."""
    rng = np.random.default_rng(actions_seed)
    obs, infos = par.reset(seed=seed)
    trace = [(obs, infos)]
    while par.agents:
        out = par.step(masked_random(rng, {a: obs[a] for a in par.agents}))
        obs = out[0]
        trace.append(out)
    return trace


def same(a, b) -> bool:
    return gymnasium.utils.env_checker.data_equivalence(a, b, exact=True)


# -- the libraries' own checks ---------------------------------------------------------------
@pytest.mark.parametrize("keys", [{}, dict(comm_range=3, window=2, reward="targets")])
def test_the_parallel_env_passes_pettingzoos_parallel_api_test(keys):
    parallel_api_test(search_env.parallel_env(**keys), num_cycles=1000)


@pytest.mark.parametrize("keys", [{}, dict(comm_range=3, comm_loss=0.2, window=3,
                                           render_mode="ansi")])
def test_the_aec_form_passes_pettingzoos_api_test(keys):
    api_test(search_env.env(**keys), num_cycles=1000)


def test_the_aec_form_passes_pettingzoos_seed_test():
    seed_test(lambda: search_env.env(T_f=120), num_cycles=500)


def test_with_replaced_invalid_actions_the_parallel_env_passes_the_unmasked_seed_test():
    parallel_seed_test(lambda: search_env.parallel_env(invalid_action="replace"), num_cycles=500)


@pytest.mark.filterwarnings("ignore:.*not having a spec")
@pytest.mark.parametrize("keys", [{}, dict(comm_range=4, window=3, reward="targets")])
def test_the_gym_env_passes_gymnasiums_check_env(keys):
    check_env(search_env.gym_env(**keys))
    check_env(gymnasium.make(search_env.GYM_ID, render_mode="rgb_array", **keys).unwrapped)


# -- seeding ---------------------------------------------------------------------------------
def test_the_same_seed_gives_the_same_episode_and_another_seed_another():
    a = play(search_env.parallel_env(T_f=80, comm_range=4), seed=11)
    b = play(search_env.parallel_env(T_f=80, comm_range=4), seed=11)
    c = play(search_env.parallel_env(T_f=80, comm_range=4), seed=12)
    assert len(a) > 2 and same(a, b)
    assert not same(a[0][0], c[0][0])  # another world: another threat map


def test_unseeded_resets_take_the_next_runs_of_the_seed_and_run_k_can_be_asked_for():
    par = search_env.parallel_env(T_f=20)
    par.reset(seed=5)
    assert par.episode == (5, 0)
    second, _ = par.reset()
    assert par.episode == (5, 1)
    again, _ = par.reset(seed=5, options={"run": 1})
    assert par.episode == (5, 1) and same(second, again)
    fresh = search_env.parallel_env(T_f=20, seed=9)  # the scenario's seed key: the default
    fresh.reset()
    assert fresh.episode == (9, 0)


def test_episode_k_of_a_batch_is_run_k_of_the_seed():
    batch = search_env.BatchEnv(n_envs=3, T_f=30)
    obs, _ = batch.reset(seed=4)
    par = search_env.parallel_env(T_f=30)
    for k in range(3):
        one, _ = par.reset(seed=4, options={"run": k})
        assert same(obs["observation"][k], np.stack([one[a]["observation"] for a in par.agents]))
        assert not k or not same(obs["observation"][k], obs["observation"][0])


# -- no truth in observations or infos --------------------------------------------------------
def _blind_sensor(par, shift):
    """Readings that do not depend on the truth (every draw 0, a detection, or pc, none:
    a fair coin), and with ``shift`` the targets moved elsewhere."""
    world = par.unwrapped.core.run.world
    u = world.u_sensor
    u[:] = np.where(u < 0.5, 0.0, par.unwrapped.scenario.search.pc)
    if shift:
        truth = world.targets_at(0)  # the world's one mask: every step's truth
        truth[:] = np.roll(truth, shift, axis=1)


def test_the_truth_never_reaches_observations_or_infos():
    """Two worlds that differ only in where the targets are, with readings that do not
    depend on it: every observation and info is the same all along, while the metrics,
    which use the truth, tell the worlds apart."""
    envs = [search_env.parallel_env(T_f=120, M=2, comm_range=5) for _ in range(2)]
    traces, rng = [[], []], [np.random.default_rng(1), np.random.default_rng(1)]
    for k, par in enumerate(envs):
        obs, infos = par.reset(seed=3)
        _blind_sensor(par, shift=37 * k)
        traces[k].append((obs, infos))
        while par.agents:
            obs, rew, term, trunc, infos = par.step(masked_random(rng[k], obs))
            traces[k].append((obs, rew, term, trunc, infos))
    assert len(traces[0]) > 10 and same(traces[0], traces[1])
    assert envs[0].metrics()["found"] > 0
    assert envs[0].metrics()["true"] != envs[1].metrics()["true"]


# -- refusals --------------------------------------------------------------------------------
def _to_the_edge(par):
    """Fly every UAV straight north until one of them cannot go on."""
    obs, _ = par.reset(seed=0)
    while all(o["action_mask"][1] for o in obs.values()):
        obs, *_ = par.step({a: 1 for a in par.agents})
    return obs


def test_an_action_outside_the_mask_is_refused_with_a_value_error():
    par = search_env.parallel_env(**NO_THREATS)
    obs = _to_the_edge(par)
    t = par.core.t
    actions = {a: int(np.argmax(o["action_mask"])) for a, o in obs.items()}
    stuck = next(a for a, o in obs.items() if not o["action_mask"][1])
    with pytest.raises(ValueError, match=f"{stuck}: move 1 \\(f\\) is not viable"):
        par.step({**actions, stuck: 1})
    with pytest.raises(ValueError, match="action 3 is not a move"):
        par.step({**actions, stuck: 3})
    with pytest.raises(ValueError, match="an action is a move"):
        par.step({**actions, stuck: 1.0})
    with pytest.raises(ValueError, match="no action given"):
        par.step({a: m for a, m in actions.items() if a != stuck})
    assert par.core.t == t  # nothing moved
    par.step(actions)
    assert par.core.t == t + 1


def test_the_gym_env_replaces_an_invalid_move_by_default_and_refuses_it_when_asked():
    for mode in ("replace", "raise"):
        gym = search_env.gym_env(invalid_action=mode, **NO_THREATS)
        obs, _ = gym.reset(seed=0)
        while obs["action_mask"][:, 1].all():
            obs, *_, info = gym.step(np.ones(gym.core.N, np.int64))
        if mode == "raise":
            with pytest.raises(ValueError, match="is not viable"):
                gym.step(np.ones(gym.core.N, np.int64))
        else:
            *_, info = gym.step(np.ones(gym.core.N, np.int64))
            assert info["replaced"] == int((obs["action_mask"][:, 1] == 0).sum()) > 0


def test_the_batch_names_the_episode_of_an_invalid_move():
    batch = search_env.BatchEnv(n_envs=4, **NO_THREATS)
    obs, _ = batch.reset(seed=0)
    while obs["action_mask"][..., 1].all():
        obs, *_ = batch.step(np.ones((4, batch.N), np.int64))
    with pytest.raises(ValueError, match=r"env 0, uav_\d: move 1 \(f\) is not viable"):
        batch.step(np.ones((4, batch.N), np.int64))


@pytest.mark.parametrize("keys, message", [
    (dict(rewrd="paper"), "rewrd: unknown field (did you mean 'reward'?)"),
    (dict(comm_rnage=4), "comm_rnage: unknown field (did you mean 'comm_range'?)"),
    (dict(N=0), "N = 0: at least one UAV"),
    (dict(comm_range=-1), "comm_range = -1.0: must be >= 0"),
    (dict(reward="score"), "reward = 'score': must be one of paper, targets"),
    (dict(window=-1), "window = -1: must be in 0..20"),
    (dict(render_mode="human"), "render_mode = 'human': must be None or one of ansi, rgb_array"),
    (dict(preset="nope"), "preset: unknown preset 'nope'"),
])
def test_an_unknown_key_or_bad_value_is_refused_naming_the_key(keys, message):
    for make in (search_env.parallel_env, search_env.env, search_env.gym_env, search_env.BatchEnv):
        with pytest.raises(ValueError) as e:
            make(**keys)
        assert message in str(e.value)


# -- the baselines are the runners ------------------------------------------------------------
def _episode(make_env, policy, seed):
    """Per-step metrics of an episode played by ``policy`` through the env."""
    e = make_env()
    e.reset(seed=seed)
    rows = [e.metrics()]
    if isinstance(e, search_env.TeamEnv):
        done = False
        while not done:
            *_, term, trunc, _ = e.step(policy(e))
            rows.append(e.metrics())
            done = term or trunc
    else:
        while e.agents:
            e.step(policy(e))
            rows.append(e.metrics())
    return rows


def _runner_rows(runner, T_f):
    rows = [runner.metrics()]
    for _ in range(T_f):
        runner.step()
        rows.append(runner.metrics())
    return [{m: r[m][0].item() for m in METRICS} for r in rows]


def _agree(env_rows, runner_rows):
    """The env's steps equal the runner's; once every UAV is lost the runner's stay put."""
    env_rows = [{m: r[m] for m in METRICS} for r in env_rows]
    n = len(env_rows)
    assert env_rows == runner_rows[:n]
    assert all(r == runner_rows[n - 1] for r in runner_rows[n:])


@pytest.mark.parametrize("strategy", search_env.BASELINES)
def test_each_baseline_through_the_env_equals_the_direct_runner(strategy):
    seed = 21
    par = lambda: search_env.parallel_env()  # noqa: E731
    runner = DirectRun(par().scenario, strategy, [0], seed=seed)
    expected = _runner_rows(runner, runner.scenario.search.T_f)
    _agree(_episode(par, search_env.Baseline(strategy), seed), expected)
    _agree(_episode(lambda: search_env.gym_env(), search_env.Baseline(strategy), seed), expected)


@pytest.mark.parametrize("strategy", ["cooperative", "coordinated", "random"])
def test_each_baseline_under_a_radio_equals_the_networked_runner(strategy):
    seed, keys = 8, dict(comm_range=4, T_f=120)
    scenario = search_env.parallel_env(**keys).scenario
    runner = make_run(scenario, strategy, [0], seed=seed)
    assert isinstance(runner, NetworkedRun)
    expected = _runner_rows(runner, 120)
    _agree(_episode(lambda: search_env.parallel_env(**keys), search_env.Baseline(strategy), seed),
           expected)


def test_a_baseline_steps_a_batch_as_the_direct_runner_steps_its_runs():
    batch = search_env.BatchEnv(n_envs=4, T_f=60)
    policy = search_env.Baseline("cooperative")
    batch.reset(seed=2)
    runner = DirectRun(batch.scenario, "cooperative", range(4), seed=2)
    while not batch.done:
        batch.step(policy(batch))
        runner.step()
        for m in METRICS:
            assert np.array_equal(batch.metrics()[m], runner.metrics()[m])


def test_the_aec_form_with_a_baseline_equals_the_direct_runner():
    aec, policy = search_env.env(T_f=50), search_env.Baseline("greedy")
    aec.reset(seed=6)
    for agent in aec.agent_iter():
        aec.step(policy(aec))
    runner = DirectRun(aec.unwrapped.scenario, "greedy", [0], seed=6)
    for _ in range(aec.unwrapped.core.t):
        runner.step()
    assert aec.unwrapped.metrics() == {m: v[0].item() for m, v in runner.metrics().items()}


# -- window, deaths, rewards ------------------------------------------------------------------
@pytest.mark.parametrize("keys", [{}, dict(comm_range=2)])
def test_the_window_is_2w_plus_1_square_centred_on_the_uav_and_padded(keys):
    W = 3
    full = search_env.parallel_env(T_f=30, **keys)
    win = search_env.parallel_env(T_f=30, window=W, **keys)
    assert win.observation_space("uav_0")["observation"].shape == (4, 2 * W + 1, 2 * W + 1)
    rng = np.random.default_rng(0)
    a, _ = full.reset(seed=1)
    b, _ = win.reset(seed=1)
    for _ in range(12):
        for agent in win.agents:
            x, y = a[agent]["pose"][:2]
            maps, view = a[agent]["observation"], b[agent]["observation"]
            assert view.shape == (4, 2 * W + 1, 2 * W + 1)
            assert np.array_equal(view[:, W, W], maps[:, y, x])
            padded = np.pad(maps, ((0, 0), (W, W), (W, W)), constant_values=-1)
            for c, fill in enumerate(search_env.PADDING):
                padded[c][padded[c] == -1] = fill
            assert np.array_equal(view, padded[:, y:y + 2 * W + 1, x:x + 2 * W + 1])
        actions = masked_random(rng, {g: a[g] for g in full.agents})
        a, *_ = full.step(actions)
        b, *_ = win.step(actions)


def test_a_window_at_the_start_shows_the_padding_south_of_the_grid():
    win = search_env.parallel_env(window=2)
    obs, _ = win.reset(seed=0)
    view = obs["uav_0"]["observation"]  # the UAV is on y = 0: rows 0, 1 are y = -2, -1
    assert (view[:, :2] == search_env.PADDING[:, None, None]).all()
    assert (view[1, 2:] == 0).all()  # in the grid nothing is scanned yet


def test_a_uav_shot_down_terminates_leaves_the_agents_and_pays_the_loss():
    par = search_env.parallel_env(pkill=0.9, M=12, T_f=200)
    policy = search_env.Baseline("random")
    par.reset(seed=1)
    while par.agents:
        before = par.agents[:]
        t = par.core.t
        obs, rewards, term, trunc, _ = par.step(policy(par))
        dead = [a for a in before if term[a]]
        if dead and len(par.agents):
            break
    assert dead and not any(trunc[a] for a in dead)
    assert all(a not in par.agents for a in dead) and par.agents
    assert all(obs[a]["action_mask"].sum() == 0 for a in dead)
    assert all(rewards[a] < 0 for a in dead)  # the survival payoff lost outweighs the scan
    with pytest.raises(ValueError, match="not a live agent"):
        par.step({**policy(par), dead[0]: 1})
    assert par.core.t == t + 1 and par.metrics()["alive"] == len(par.agents)


def test_the_paper_reward_is_the_cells_exploration_and_confirmation_terms():
    par = search_env.parallel_env(M=0)
    par.reset(seed=0)
    _, rewards, *_ = par.step({a: 1 for a in par.agents})
    assert rewards == {a: 0.5 for a in par.agents}  # rho_e of an unscanned cell, rho_f = 0
    # a cell scanned once with a detection: P = 0.8 * 0.5 / (0.8 * 0.5 + 0.1 * 0.5) >= beta
    p = 0.8 / 0.9
    expected = 0.5 * 0.5 + ((0.8 - 0.1) * p + 0.1)
    ses = par.core.session
    cell = int(ses.grid.cell_of[ses.fleet.committed[0, 0]])
    ses.maps.target_probability[0, cell], ses.maps.certainty[0, cell] = p, 0.5
    _, rewards, *_ = par.step({a: 1 for a in par.agents})
    assert rewards["uav_0"] == pytest.approx(expected)


def test_the_targets_reward_sums_to_the_true_confirmations_minus_the_uavs_lost():
    par, policy = search_env.parallel_env(reward="targets"), search_env.Baseline("cooperative")
    par.reset(seed=4)
    total = 0.0
    while par.agents:
        total += sum(par.step(policy(par))[1].values())
    m = par.metrics()
    assert m["true"] > 0 and total == pytest.approx(m["true"] - (5 - m["alive"]))


def test_the_team_reward_is_the_sum_of_the_agents():
    par, gym = search_env.parallel_env(T_f=60), search_env.gym_env(T_f=60)
    policy = search_env.Baseline("greedy")
    par.reset(seed=2)
    gym.reset(seed=2)
    while par.agents:
        r_par = sum(par.step(policy(par))[1].values())
        assert gym.step(policy(gym))[1] == pytest.approx(r_par)


def test_render_draws_the_grid_as_text_and_as_an_image():
    txt = search_env.parallel_env(render_mode="ansi", Lx=12, Ly=9)
    txt.reset(seed=0)
    lines = txt.render().splitlines()
    assert len(lines) == 10 and all(len(r) == 12 for r in lines[1:])
    img = search_env.gym_env(render_mode="rgb_array")
    img.reset(seed=0)
    assert img.render().shape == (160, 160, 3)


# -- packaging (that only sim_bridge.env imports pettingzoo or gymnasium: tests/test_layout.py) -
def test_without_the_extra_the_import_error_names_the_install_command():
    code = "import sys; sys.modules['pettingzoo'] = None; import sim_bridge.env"
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT)
    assert r.returncode != 0
    assert ("ImportError: sim_bridge.env needs pettingzoo: pip install 'coopsearch[env]'"
            in r.stderr.splitlines()[-1])
