#include "mpi/slices.h"

#include <gtest/gtest.h>

#include <numeric>
#include <vector>

#include "mpi/comm.h"
#include "util/error.h"

// One process (the unit tests run alone); tests/cli/mpi.bats runs the tools on several.
namespace tl::mpi {
namespace {

TEST(RowSlices, CoverTheRowsInOrderAsEvenlyAsWholeRowsAllow) {
  for (const int rows : {1, 5, 16, 17, 100, 1024}) {
    const RowSlices slices(rows);
    EXPECT_EQ(slices.count(), std::min(rows, 16));
    EXPECT_EQ(slices.begin(0), 0);
    EXPECT_EQ(slices.end(slices.count() - 1), rows);
    for (int s = 0; s < slices.count(); ++s) {
      const int n = slices.end(s) - slices.begin(s);
      EXPECT_GE(n, rows / slices.count()) << rows << " rows, slice " << s;
      EXPECT_LE(n, rows / slices.count() + 1) << rows << " rows, slice " << s;
      EXPECT_EQ(slices.owner(s), 0);  // alone, every slice is this process's
    }
    EXPECT_EQ(int(slices.mine().size()), slices.count());
    EXPECT_EQ(slices.rows_mine(), rows);
  }
  EXPECT_THROW(RowSlices(0), Error);
  EXPECT_THROW(RowSlices(4, 0), Error);
}

TEST(RowSlices, InUnitsBeginOnWholeUnits) {
  // 100 rows in blocks of 8: 13 blocks, the last of 4 rows.
  const RowSlices slices(100, 16, 8);
  EXPECT_EQ(slices.count(), 13);
  for (int s = 0; s < slices.count(); ++s) {
    EXPECT_EQ(slices.begin(s), 8 * s);
  }
  EXPECT_EQ(slices.end(12), 100);
  // 200 blocks of 5 rows in 16 slices: 12 or 13 blocks each.
  const RowSlices wide(1000, 16, 5);
  EXPECT_EQ(wide.count(), 16);
  EXPECT_EQ(wide.end(15), 1000);
  for (int s = 0; s < wide.count(); ++s) {
    EXPECT_EQ(wide.begin(s) % 5, 0);
    const int blocks = (wide.end(s) - wide.begin(s)) / 5;
    EXPECT_TRUE(blocks == 12 || blocks == 13) << "slice " << s << ": " << blocks;
  }
  EXPECT_EQ(RowSlices(3, 16, 8).count(), 1);
  EXPECT_EQ(RowSlices(3, 16, 8).end(0), 3);
  EXPECT_THROW(RowSlices(4, 16, 0), Error);
}

TEST(RowSlices, GivenBoundsMayLeaveSlicesEmpty) {
  const RowSlices slices(std::vector<int>{0, 3, 3, 7});
  EXPECT_EQ(slices.count(), 3);
  EXPECT_EQ(slices.begin(1), 3);
  EXPECT_EQ(slices.end(1), 3);
  EXPECT_EQ(slices.end(2), 7);
  EXPECT_EQ(slices.rows_mine(), 7);
  std::vector<double> values{1, 2, 3};
  share(slices, values, 1);
  std::vector<double> sum;
  ordered_sum(slices, sum, 1, [&](int s, std::span<double> part) { part[0] = s; });
  EXPECT_EQ(sum[0], 3.0);
  EXPECT_THROW(RowSlices(std::vector<int>{0}), Error);
  EXPECT_THROW(RowSlices(std::vector<int>{1, 3}), Error);
  EXPECT_THROW(RowSlices(std::vector<int>{0, 4, 3}), Error);
}

// The sum is each slice's from zero, added in slice order: not one running sum over the rows.
TEST(OrderedSum, AddsEachSlicesSumInSliceOrder) {
  const RowSlices slices(40, 4);
  // Row y adds 1 / (y + 1) to element 0 and y to element 1.
  auto add = [&](int s, std::span<double> part) {
    ASSERT_EQ(part.size(), 2u);
    EXPECT_EQ(part[0], 0.0);
    for (int y = slices.begin(s); y < slices.end(s); ++y) {
      part[0] += 1.0 / (y + 1);
      part[1] += y;
    }
  };
  std::vector<double> sum;
  EXPECT_EQ(ordered_sum(slices, sum, 2, add), 0);
  double expect = 0;
  for (int s = 0; s < slices.count(); ++s) {
    double part = 0;
    for (int y = slices.begin(s); y < slices.end(s); ++y) part += 1.0 / (y + 1);
    expect = s == 0 ? part : expect + part;
  }
  ASSERT_EQ(sum.size(), 2u);
  EXPECT_EQ(sum[0], expect);  // bit for bit
  EXPECT_EQ(sum[1], 40.0 * 39 / 2);
}

TEST(OrderedSum, CombinesWithTheGivenFold) {
  const RowSlices slices(10, 5);
  std::vector<double> peak;
  ordered_sum(
      slices, peak, 1, [&](int s, std::span<double> part) { part[0] = double((s * 7) % 5); },
      [](std::span<double> into, std::span<const double> part) {
        into[0] = std::max(into[0], part[0]);
      });
  EXPECT_EQ(peak, std::vector<double>{4.0});
}

TEST(GatherRows, AloneKeepsTheDataAndChecksItsSize) {
  const RowSlices slices(6, 3);
  std::vector<float> data(2 * 6 * 4);
  std::iota(data.begin(), data.end(), 0.0f);
  const std::vector<float> before = data;
  gather_rows(slices, data, 4, 2, 6 * 4);
  EXPECT_EQ(data, before);
  EXPECT_THROW(gather_rows(slices, std::span(data).first(30), 4, 2, 6 * 4), Error);
  EXPECT_THROW(gather_rows(slices, data, 4, 2, 5), Error);  // planes overlap
}

TEST(Share, AloneKeepsTheValuesAndChecksTheirCount) {
  const RowSlices slices(6, 3);
  std::vector<double> values{1, 2, 3, 4, 5, 6};
  share(slices, values, 2);
  EXPECT_EQ(values, (std::vector<double>{1, 2, 3, 4, 5, 6}));
  EXPECT_THROW(share(slices, values, 3), Error);
}

TEST(GatherRows, DoublesAloneKeepTheData) {
  const RowSlices slices(4, 2);
  std::vector<double> data{1, 2, 3, 4, 5, 6, 7, 8};
  gather_rows(slices, data, 2);
  EXPECT_EQ(data, (std::vector<double>{1, 2, 3, 4, 5, 6, 7, 8}));
}

TEST(World, AloneIsOneProcessWithoutALauncher) {
  EXPECT_EQ(size(), 1);
  EXPECT_EQ(rank(), 0);
  EXPECT_TRUE(root());
  EXPECT_EQ(local_size(), 1);
  EXPECT_EQ(gather(2.5), std::vector<double>{2.5});
}

}  // namespace
}  // namespace tl::mpi
