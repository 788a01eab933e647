#include "libavd/core/assignment.h"

#include <cmath>
#include <limits>

#include "libavd/core/error.h"

namespace avd {

// Rows are added one at a time; each addition grows a tree of tight edges (reduced cost 0 under
// the row and column potentials u, v) from the new row until a free column is reached, then
// flips the path. p[c]: the row holding column c (1-based, 0: free); way[c]: the column before c
// on the path.
std::vector<int> MinCostAssignment(const std::vector<std::vector<double>>& cost) {
  const size_t n = cost.size();
  if (n == 0) return {};
  const size_t m = cost[0].size();
  if (m < n) throw Error("core.assignment", StrCat(n, " rows cannot take distinct columns of ", m));
  for (const auto& row : cost) {
    if (row.size() != m) throw Error("core.assignment", "rows of different lengths");
    for (double c : row) {
      // A NaN would never be the least and the search below would not end.
      if (!std::isfinite(c)) throw Error("core.assignment", StrCat("a cost is ", c));
    }
  }
  constexpr double kInf = std::numeric_limits<double>::infinity();
  std::vector<double> u(n + 1, 0), v(m + 1, 0);
  std::vector<size_t> p(m + 1, 0), way(m + 1, 0);
  for (size_t r = 1; r <= n; ++r) {
    p[0] = r;
    size_t c0 = 0;
    std::vector<double> minv(m + 1, kInf);
    std::vector<bool> used(m + 1, false);
    do {
      used[c0] = true;
      const size_t r0 = p[c0];
      double delta = kInf;
      size_t c1 = 0;
      for (size_t c = 1; c <= m; ++c) {
        if (used[c]) continue;
        const double cur = cost[r0 - 1][c - 1] - u[r0] - v[c];
        if (cur < minv[c]) {
          minv[c] = cur;
          way[c] = c0;
        }
        if (minv[c] < delta) {
          delta = minv[c];
          c1 = c;
        }
      }
      for (size_t c = 0; c <= m; ++c) {
        if (used[c]) {
          u[p[c]] += delta;
          v[c] -= delta;
        } else {
          minv[c] -= delta;
        }
      }
      c0 = c1;
    } while (p[c0] != 0);
    do {
      const size_t c1 = way[c0];
      p[c0] = p[c1];
      c0 = c1;
    } while (c0 != 0);
  }
  std::vector<int> out(n, -1);
  for (size_t c = 1; c <= m; ++c) {
    if (p[c] != 0) out[p[c] - 1] = static_cast<int>(c - 1);
  }
  return out;
}

}  // namespace avd
