r"""The order to visit a plan's poses in: a short open tour from the start pose.

Given the move time C[a, b] between every two poses (`station.plan.motion`) the order is
an open travelling-salesman path that starts at the robot's start pose and may end
anywhere. The heuristic is the classic local search (Lin 1965; Or 1976; see Johnson &
McGeoch, "The travelling salesman problem: a case study in local optimization", 1997):

1. nearest neighbour from the start pose (each restart after the first picks at random
   among the three nearest, seeded);
2. 2-opt: reverse a stretch p[i+1..j] when C[p_i, p_j] + C[p_i+1, p_j+1] is less than
   C[p_i, p_i+1] + C[p_j, p_j+1] (the last pose has no successor, so its edge costs 0);
3. Or-opt: move a stretch of 1 to 3 poses, either way round, to the place where it costs
   least; 2 and 3 repeat until neither improves the tour;
4. the shortest of `restarts` such tours.

A forbidden move (one whose cable path would touch a link) is given a large penalty in C
by the caller, so the search routes around it where it can.
"""

from __future__ import annotations

import numpy as np

_EPS = 1e-9


def path_cost(cost: np.ndarray, path: np.ndarray) -> float:
    """Sum of C along an open path (node indices)."""
    return float(np.sum(cost[path[:-1], path[1:]]))


def nearest_neighbour(cost: np.ndarray, start: int, rng: np.random.Generator | None = None,
                      choices: int = 3) -> np.ndarray:
    """Greedy open path from `start`; with rng, each step picks among the `choices` nearest."""
    m = cost.shape[0]
    visited = np.zeros(m, bool)
    visited[start] = True
    path = [start]
    for _ in range(m - 1):
        row = np.where(visited, np.inf, cost[path[-1]])
        if rng is None:
            k = int(np.argmin(row))
        else:
            nearest = np.argsort(row)[: min(choices, m - len(path))]
            k = int(rng.choice(nearest))
        visited[k] = True
        path.append(k)
    return np.array(path)


def _with_end(cost: np.ndarray) -> np.ndarray:
    """C with a virtual END node (index m) that every node reaches at no cost, so the open
    path's last pose is an ordinary edge to END and every move is one formula."""
    m = cost.shape[0]
    out = np.zeros((m + 1, m + 1))
    out[:m, :m] = cost
    return out


def _best_two_opt(cost: np.ndarray, p: np.ndarray) -> tuple[float, int, int]:
    """Best 2-opt move on path p (END last): reverse p[i+1..j]; (delta, i, j)."""
    head, tail = p[:-1], p[1:]
    delta = (cost[head[:, None], head[None, :]] + cost[tail[:, None], tail[None, :]]
             - cost[head, tail][:, None] - cost[head, tail][None, :])
    delta = np.triu(delta, 2) + np.tril(np.full(delta.shape, np.inf), 1)
    k = int(np.argmin(delta))
    i, j = divmod(k, delta.shape[1])
    return float(delta[i, j]), i, j


def _best_or_opt(cost: np.ndarray, p: np.ndarray, length: int
                 ) -> tuple[float, int, int, bool]:
    """Best move of the stretch p[s..s+length-1] to between p[k] and p[k+1], either way
    round; (delta, s, k, reversed)."""
    m = p.size - 1  # p[m] is END
    s = np.arange(1, m - length + 1)
    if s.size == 0:
        return np.inf, 0, 0, False
    e = s + length - 1
    removal = cost[p[s - 1], p[e + 1]] - cost[p[s - 1], p[s]] - cost[p[e], p[e + 1]]
    k = np.arange(m)
    here, after = p[k], p[k + 1]
    edge = cost[here, after][None, :]
    forward = cost[here[None, :], p[s][:, None]] + cost[p[e][:, None], after[None, :]] - edge
    backward = cost[here[None, :], p[e][:, None]] + cost[p[s][:, None], after[None, :]] - edge
    inside = (k[None, :] >= (s - 1)[:, None]) & (k[None, :] <= e[:, None])
    forward = np.where(inside, np.inf, forward) + removal[:, None]
    backward = np.where(inside, np.inf, backward) + removal[:, None]
    f, b = int(np.argmin(forward)), int(np.argmin(backward))
    if forward.flat[f] <= backward.flat[b]:
        row, col = divmod(f, m)
        return float(forward.flat[f]), int(s[row]), col, False
    row, col = divmod(b, m)
    return float(backward.flat[b]), int(s[row]), col, True


def _move_stretch(p: np.ndarray, s: int, length: int, k: int, reverse: bool) -> np.ndarray:
    piece = p[s : s + length][::-1] if reverse else p[s : s + length]
    rest = np.concatenate([p[:s], p[s + length :]])
    at = k + 1 if k < s else k + 1 - length  # position after p[k] once the stretch is out
    return np.concatenate([rest[:at], piece, rest[at:]])


def improve(cost: np.ndarray, path: np.ndarray, max_moves: int = 10_000) -> np.ndarray:
    """Apply the best 2-opt move while one shortens the path, then the best Or-opt move
    (stretches of 1..3), until neither does."""
    c = _with_end(np.asarray(cost, float))
    p = np.append(path, cost.shape[0])
    for _ in range(max_moves):
        best = _best_two_opt(c, p)
        kind = "2-opt"
        if best[0] >= -_EPS:  # a 2-opt local optimum: try moving stretches
            for length in (1, 2, 3):
                candidate = _best_or_opt(c, p, length)
                if candidate[0] < best[0]:
                    best, kind = candidate, f"or-{length}"
        if best[0] >= -_EPS:
            break
        if kind == "2-opt":
            _, i, j = best
            p[i + 1 : j + 1] = p[i + 1 : j + 1][::-1]
        else:
            _, s, k, reverse = best
            p = _move_stretch(p, s, int(kind[-1]), k, reverse)
    return p[:-1]


def order_tour(cost: np.ndarray, start: int = 0, *, restarts: int = 4,
               seed: int = 0) -> np.ndarray:
    """The shortest open path from `start` through every node that the heuristic finds in
    `restarts` tries (module docstring); returns the node indices, `start` first."""
    cost = np.asarray(cost, float)
    rng = np.random.default_rng(seed)
    best, best_cost = None, np.inf
    for attempt in range(max(1, restarts)):
        path = nearest_neighbour(cost, start, None if attempt == 0 else rng)
        path = improve(cost, path)
        value = path_cost(cost, path)
        if value < best_cost - _EPS:
            best, best_cost = path, value
    assert best is not None
    return best
