// The assignment problem (the Hungarian method, Kuhn–Munkres, in its O(n²·m) potentials form):
// rows matched to distinct columns at the least total cost. The pipeline gives each visual turn
// its own sound with it (paper §IV-A: several collisions, several sounds).
#pragma once

#include <vector>

namespace avd {

// cost[r][c] for rows r < n and columns c < m, n <= m (every row must have the same m; finite
// values). Returns, per row, its column: each row gets one, no column two, and the sum of the
// chosen costs is the least possible. A row that may stay unmatched is given columns of its own
// (a "none" column with the cost of going without).
std::vector<int> MinCostAssignment(const std::vector<std::vector<double>>& cost);

}  // namespace avd
