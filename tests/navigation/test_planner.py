"""The global costmap's inflation and the NavFn-like planner against hand-checkable grids."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import ndimage

from ducct.messages import CorridorMap, LaserScan
from ducct.navigation.costmap import INSCRIBED, LETHAL, CostmapConfig, GlobalCostmap, inflation_cost
from ducct.navigation.planner import (COST_NEUTRAL, COST_OBS, POT_HIGH, NavfnPlanner, PlannerConfig, descend, potential,
                                     traversal_cost)


def test_inflation_cost_is_nav2s_compute_cost():
    # InflationLayer::computeCost with inscribed 0.22, scaling 3.0, radius 0.7 (nav2_bringup)
    d = np.array([0.0, 0.1, 0.22, 0.25, 0.5, 0.7, 0.75])
    expected = [254, 253, 253, int(252 * math.exp(-3.0 * 0.03)), int(252 * math.exp(-3.0 * 0.28)),
                int(252 * math.exp(-3.0 * 0.48)), 0]
    assert inflation_cost(d, 0.22, 3.0, 0.7).tolist() == expected


def test_master_grid_equals_the_euclidean_distance_transform_of_both_layers():
    cm = GlobalCostmap(CostmapConfig(), CorridorMap.rectangle(10.0, 4.0))
    assert cm.cost[0, 50] == LETHAL and cm.cost[40, 50] == 0  # the wall at y = 0; 2 m from every wall
    assert cm.cost[14, 50] == int(252 * math.exp(-3.0 * (14 * 0.05 - 0.22)))  # 0.70 m from the wall's cells
    rng = np.random.default_rng(3)
    cm.obstacle[rng.integers(0, cm.height, 40), rng.integers(0, cm.width, 40)] = True
    cm.inflate()
    d = ndimage.distance_transform_edt(~(cm.static | cm.obstacle)) * cm.res
    assert np.array_equal(cm.cost, inflation_cost(d, 0.22, 3.0, 0.7))


def test_scan_marks_hits_clears_along_beams_and_drops_max_range_beams():
    cm = GlobalCostmap(CostmapConfig(), CorridorMap.rectangle(10.0, 4.0))
    pose = np.array([5.0, 2.0, 0.0])
    # beam 0 hits at 1.0 m ahead, beam 1 (left) reports range_max (no hit), beam 2 (behind) at 2.8 m
    scan = LaserScan(0.0, np.array([0.0, math.pi / 2, math.pi]), np.array([1.0, 3.5, 2.8]), 0.12, 3.5)
    cm.obstacle[cm.cells(np.array([[5.5, 2.0], [5.0, 2.6]]))] = True  # stale marks on beam 0 and beam 1
    cm.update(pose, scan)
    marked = set(zip(*np.nonzero(cm.obstacle)))
    i, j = cm.cells(np.array([[6.0, 2.0], [5.0, 2.6]]))
    assert (i[0], j[0]) in marked  # the hit 1 m ahead
    assert (i[1], j[1]) in marked  # a max-range beam clears nothing (laser_geometry drops it)
    assert len(marked) == 2  # 5.5 m cleared by beam 0; 2.8 m behind: beyond obstacle_max_range 2.5
    assert cm.cost[cm.cells(np.array([[6.1, 2.0]]))][0] == INSCRIBED


def test_potential_is_exact_along_axes_and_between_euclidean_and_manhattan():
    # uniform cost 50 inside NavFn's impassable border: along a grid line the update is exact
    # (50 per cell); elsewhere its quadratic fit of the eikonal solution lies between the
    # Euclidean and the 4-connected (Manhattan) cost, even with NavFn's threshold buffers
    c = np.full((43, 63), COST_NEUTRAL, dtype=np.uint8)
    pot = potential(c, 21, 31, -1, -1, False)  # no goal cell: the propagation runs to its end
    assert pot.dtype == np.float32
    assert np.all(pot[0] == POT_HIGH) and np.all(pot[:, -1] == POT_HIGH)  # setupNavFn's border
    ii, jj = np.mgrid[1:42, 1:62]
    inner = pot[1:42, 1:62].astype(float)
    eu = 50.0 * np.hypot(ii - 21, jj - 31)
    assert pot[21, 56] == 50.0 * 25 and pot[1, 31] == 50.0 * 20
    assert np.all(inner >= eu - 1e-3) and np.all(inner <= 50.0 * (np.abs(ii - 21) + np.abs(jj - 31)) + 1e-3)
    # the fit's error shrinks with distance (measured with NavFn's buffers: at most 6.97 % from
    # 10 cells, 4.53 % from 20)
    for cells, bound in ((10, 1.07), (20, 1.046)):
        far = eu >= 50.0 * cells
        assert np.all(inner[far] <= bound * eu[far])


def test_propagation_stops_once_the_goal_cell_has_a_potential():
    # propNavFnDijkstra(atStart = true): the cycle in which the goal cell gets a value is the last,
    # so the wave has not reached the cells beyond it; A* reaches it having touched fewer cells
    c = np.full((21, 81), COST_NEUTRAL, dtype=np.uint8)
    full = potential(c, 10, 5, -1, -1, False)
    pot = potential(c, 10, 5, 10, 40, False)
    assert pot[10, 40] == full[10, 40] == 50.0 * 35
    assert np.all(pot[:, 45:] == POT_HIGH)
    astar = potential(c, 10, 5, 10, 40, True)
    assert astar[10, 40] < POT_HIGH and (astar < POT_HIGH).sum() < (pot < POT_HIGH).sum()


def test_planned_path_length_around_a_wall_with_a_gap():
    # a 40 x 20 cell grid (1 m cells), free space except a wall at column 20 with a gap in rows
    # 0..2. NavFn puts cell k at k m (worldToMap rounds) and its border is impassable, so the
    # gap's last free point is (20, 2); start (5, 10), goal (35, 10): the taut path through that
    # corner is 2 hypot(15, 8) long (NavFn's: 2.1 % longer, measured)
    cm = GlobalCostmap(CostmapConfig(resolution=1.0, robot_radius=0.01, inflation_radius=0.01),
                       CorridorMap(40.0, 20.0, np.zeros((0, 4))))
    cm.obstacle[3:, 20] = True
    cm.inflate()
    path = NavfnPlanner(PlannerConfig()).plan(cm, np.array([5.0, 10.0]), np.array([35.0, 10.0]))
    length = np.linalg.norm(np.diff(path, axis=0), axis=1).sum()
    taut = 2 * math.hypot(15.0, 8.0)
    assert taut <= length <= taut * 1.05
    assert np.all(path[:, 1][np.abs(path[:, 0] - 20.0) < 1.0] <= 2.0 + 1e-6)  # through the gap
    assert np.allclose(path[0], [5.0, 10.0]) and np.allclose(path[-1], [35.0, 10.0])


def test_no_path_when_walled_off_and_tolerance_takes_the_nearest_reached_point():
    cm = GlobalCostmap(CostmapConfig(resolution=1.0, robot_radius=0.01, inflation_radius=0.01),
                       CorridorMap(20.0, 10.0, np.zeros((0, 4))))
    cm.obstacle[:, 10] = True
    cm.inflate()
    planner = NavfnPlanner(PlannerConfig(tolerance=0.5))
    assert planner.plan(cm, np.array([2.0, 5.0]), np.array([15.0, 5.0])) is None
    cm.obstacle[:, 10] = False
    cm.obstacle[5, 15] = True  # the goal's cell itself lethal: the square of points 1 m apart finds one 1 m away
    cm.inflate()
    path = NavfnPlanner(PlannerConfig(tolerance=1.0)).plan(cm, np.array([2.0, 5.0]), np.array([15.0, 5.0]))
    assert path is not None and np.linalg.norm(path[-1] - [15.0, 5.0]) == pytest.approx(1.0)


def test_inscribed_cells_are_impassable_but_the_robot_cell_is_cleared():
    # NavFn::setCostmap: int(50 + 0.8 c) (C truncates: 251 for 252), COST_OBS from INSCRIBED
    c = traversal_cost(np.array([[0, 100, 252, 253, 254]], dtype=np.uint8))
    assert c.dtype == np.uint8 and c[0].tolist() == [50, 130, 251, COST_OBS, COST_OBS]
    cm = GlobalCostmap(CostmapConfig(), CorridorMap.rectangle(10.0, 4.0))
    cm.obstacle[cm.cells(np.array([[3.1, 2.0]]))] = True  # the robot 0.1 m from a hit: in the inscribed zone
    cm.inflate()
    path = NavfnPlanner(PlannerConfig()).plan(cm, np.array([3.0, 2.0]), np.array([8.0, 2.0]))
    assert path is None  # every neighbour of the robot's cell is inscribed too (NavFn fails the same way)
    path = NavfnPlanner(PlannerConfig()).plan(cm, np.array([2.8, 2.0]), np.array([8.0, 2.0]))
    assert path is not None and np.min(np.linalg.norm(path - [3.125, 2.025], axis=1)) > 0.22


def test_descend_follows_a_straight_potential():
    # NavFn::calcPath from the goal cell in half-cell steps straight down to the robot's cell
    c = np.full((11, 41), COST_NEUTRAL, dtype=np.uint8)
    pot = potential(c, 5, 2, -1, -1, False)
    pts = descend(pot, 5, 38, 5, 2, 0.5)
    assert np.allclose(pts[:, 1], 5.0) and pts[0, 0] == 38.0 and pts[-1, 0] == 2.0
    assert np.all(np.diff(pts[:, 0]) < 0) and np.allclose(np.diff(pts[:-1, 0]), -0.5)


def test_robot_in_the_goals_cell_gives_the_goal_twice():
    # calcPath stops at once (the goal cell is the robot's, potential 0) with one point, and
    # smoothApproachToGoal appends the goal: a zero-length plan (the controller takes its one point)
    cm = GlobalCostmap(CostmapConfig(), CorridorMap.rectangle(10.0, 4.0))
    path = NavfnPlanner(PlannerConfig()).plan(cm, np.array([8.01, 2.01]), np.array([8.0, 2.0]))
    assert path.shape == (2, 2) and np.allclose(path, [[8.0, 2.0], [8.0, 2.0]])
