"""The global costmap's inflation and the NavFn-like planner against hand-checkable grids."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import ndimage

from ducct.messages import CorridorMap, LaserScan
from ducct.navigation.costmap import INSCRIBED, LETHAL, CostmapConfig, GlobalCostmap, inflation_cost
from ducct.navigation.planner import NavfnPlanner, PlannerConfig, descend, potential, traversal_cost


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
    # uniform cost 50: along a grid line NavFn's update is exact (50 per cell); elsewhere its
    # quadratic fit of the eikonal solution lies between the Euclidean and the 4-connected
    # (Manhattan) cost
    c = np.full((41, 61), 50.0)
    pot = potential(c, 20, 30, -1, -1, 0.0)
    ii, jj = np.mgrid[0:41, 0:61]
    eu = 50.0 * np.hypot(ii - 20, jj - 30)
    assert pot[20, 55] == pytest.approx(50.0 * 25) and pot[0, 30] == pytest.approx(50.0 * 20)
    assert np.all(pot >= eu - 1e-9) and np.all(pot <= 50.0 * (np.abs(ii - 20) + np.abs(jj - 30)) + 1e-9)
    # the fit's error shrinks with distance (measured: at most 7.0 % from 10 cells, 4.5 % from 20)
    for cells, bound in ((10, 1.07), (20, 1.045)):
        far = eu >= 50.0 * cells
        assert np.all(pot[far] <= bound * eu[far])


def test_planned_path_length_around_a_wall_with_a_gap():
    # a 40 x 20 cell grid, free space except a wall at column 20 with a gap in rows 0..2 (a corner
    # at (x, y) = (20, 3) cells); start (5, 10), goal (35, 10): the taut path goes through the
    # corner: 2 sqrt(15^2 + 7^2) cells
    cm = GlobalCostmap(CostmapConfig(resolution=1.0, robot_radius=0.01, inflation_radius=0.01),
                       CorridorMap(40.0, 20.0, np.zeros((0, 4))))
    cm.obstacle[3:, 20] = True
    cm.inflate()
    path = NavfnPlanner(PlannerConfig()).plan(cm, np.array([5.5, 10.5]), np.array([35.5, 10.5]))
    length = np.linalg.norm(np.diff(path, axis=0), axis=1).sum()
    taut = 2 * math.hypot(15.0, 7.5)
    assert taut <= length <= taut * 1.05
    assert np.all(path[:, 1][np.abs(path[:, 0] - 20.5) < 0.5] < 3.0 + 1e-9)  # through the gap
    assert np.allclose(path[0], [5.5, 10.5]) and np.allclose(path[-1], [35.5, 10.5])


def test_no_path_when_walled_off_and_tolerance_takes_the_nearest_free_cell():
    cm = GlobalCostmap(CostmapConfig(resolution=1.0, robot_radius=0.01, inflation_radius=0.01),
                       CorridorMap(20.0, 10.0, np.zeros((0, 4))))
    cm.obstacle[:, 10] = True
    cm.inflate()
    planner = NavfnPlanner(PlannerConfig(tolerance=0.5))
    assert planner.plan(cm, np.array([2.5, 5.5]), np.array([15.5, 5.5])) is None
    cm.obstacle[:, 10] = False
    cm.obstacle[5, 15] = True  # the goal cell itself lethal: the nearest free cell 1 cell away
    cm.inflate()
    path = NavfnPlanner(PlannerConfig(tolerance=1.0)).plan(cm, np.array([2.5, 5.5]), np.array([15.5, 5.5]))
    assert path is not None and np.linalg.norm(path[-1] - [15.5, 5.5]) == pytest.approx(1.0)


def test_inscribed_cells_are_impassable_but_the_robot_cell_is_cleared():
    c = traversal_cost(np.array([[0, 100, 252, 253, 254]], dtype=np.uint8))
    assert c[0, :3].tolist() == [50.0, 130.0, pytest.approx(50 + 0.8 * 252)] and np.isinf(c[0, 3:]).all()
    cm = GlobalCostmap(CostmapConfig(), CorridorMap.rectangle(10.0, 4.0))
    cm.obstacle[cm.cells(np.array([[3.1, 2.0]]))] = True  # the robot 0.1 m from a hit: in the inscribed zone
    cm.inflate()
    path = NavfnPlanner(PlannerConfig()).plan(cm, np.array([3.0, 2.0]), np.array([8.0, 2.0]))
    assert path is None  # every neighbour of the robot's cell is inscribed too (NavFn fails the same way)
    path = NavfnPlanner(PlannerConfig()).plan(cm, np.array([2.8, 2.0]), np.array([8.0, 2.0]))
    assert path is not None and np.min(np.linalg.norm(path - [3.125, 2.025], axis=1)) > 0.22


def test_descend_follows_a_straight_potential():
    c = np.full((11, 41), 50.0)
    pot = potential(c, 5, 2, -1, -1, 0.0)
    pts = descend(pot, 5, 38, 5, 2, 0.5)
    assert np.allclose(pts[:, 1], 5.5) and pts[0, 0] == 38.5 and pts[-1, 0] == 2.5
    assert np.all(np.diff(pts[:, 0]) < 0)
