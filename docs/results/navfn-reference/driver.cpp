// stdin: int32 H, W, si, sj, gi, gj, astar; uint8 cost[H*W] (the costmap, robot cell cleared)
// stdout: float32 pot[H*W]; int32 npath; float32 x[npath], y[npath] (calcPath from (gi, gj))
#include <cstdio>
#include <vector>
#include <algorithm>
#include "nav2_navfn_planner/navfn.hpp"
int main() {
  int h[7];
  if (fread(h, sizeof(int), 7, stdin) != 7) return 1;
  int H = h[0], W = h[1];
  std::vector<unsigned char> cost(H * W);
  if (fread(cost.data(), 1, H * W, stdin) != (size_t)(H * W)) return 1;
  nav2_navfn_planner::NavFn nav(W, H);
  nav.setNavArr(W, H);
  nav.setCostmap(cost.data(), true, true);
  int map_start[2] = {h[3], h[2]}, map_goal[2] = {h[5], h[4]};
  nav.setStart(map_goal);
  nav.setGoal(map_start);
  auto never = []() {return false;};
  if (h[6]) nav.calcNavFnAstar(never); else nav.calcNavFnDijkstra(never, true);
  fwrite(nav.potarr, sizeof(float), H * W, stdout);
  int n = nav.calcPath(4 * std::max(W, H), map_goal);
  int len = n > 0 ? nav.getPathLen() : 0;
  fwrite(&len, sizeof(int), 1, stdout);
  if (len) { fwrite(nav.getPathX(), sizeof(float), len, stdout); fwrite(nav.getPathY(), sizeof(float), len, stdout); }
  return 0;
}
