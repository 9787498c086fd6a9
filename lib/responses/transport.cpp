#include "responses/transport.h"

#include <algorithm>

#include "util/error.h"

namespace tl::responses {

cv::Mat exitance(const Reader& rd, const cv::Mat& light, const Progress& progress) {
  const Info& info = rd.info();
  if (light.type() != CV_32FC3)
    throw Error("internal: exitance needs a CV_32FC3 light image");
  if (!info.roi.inside({light.cols, light.rows}))
    throw Error("the light image (" + std::to_string(light.cols) + "x" +
                    std::to_string(light.rows) + ") does not contain the sample's ROI " +
                    to_string(info.roi),
                "use an image at projector resolution");
  const int k = info.kernel_size, h = k / 2;
  cv::Mat out(light.size(), CV_32FC3, cv::Scalar::all(0));

  // Rows of the sample grid that receive any light; the rest are never read.
  std::vector<int> lit_rows;
  for (int y = 0; y < info.height; ++y) {
    const cv::Vec3f* row = light.ptr<cv::Vec3f>(info.roi.y + y) + info.roi.x;
    for (int x = 0; x < info.width; ++x)
      if (row[x][0] != 0 || row[x][1] != 0 || row[x][2] != 0) {
        lit_rows.push_back(y);
        break;
      }
  }

  const std::size_t row_floats = info.row_floats();
  std::vector<float> buf(row_floats);
  for (std::size_t i = 0; i < lit_rows.size(); ++i) {
    const int y = lit_rows[i];
    rd.read_rows(y, 1, std::span<float>(buf));
    const int py = info.roi.y + y;
    const cv::Vec3f* lrow = light.ptr<cv::Vec3f>(py) + info.roi.x;
    for (int x = 0; x < info.width; ++x) {
      const cv::Vec3f li = lrow[x];
      if (li[0] == 0 && li[1] == 0 && li[2] == 0) continue;
      const int px = info.roi.x + x;
      const float* r = buf.data() + std::size_t(x) * info.window() * 3;
      for (int dy = -h; dy <= h; ++dy) {
        const int oy = py + dy;
        if (oy < 0 || oy >= out.rows) continue;
        cv::Vec3f* orow = out.ptr<cv::Vec3f>(oy);
        for (int dx = -h; dx <= h; ++dx) {
          const int ox = px + dx;
          if (ox < 0 || ox >= out.cols) continue;
          const float* w = r + window_index(k, dx, dy, 0);
          orow[ox][0] += li[0] * w[0];
          orow[ox][1] += li[1] * w[1];
          orow[ox][2] += li[2] * w[2];
        }
      }
    }
    report(progress, double(i + 1) / lit_rows.size(), "light transport");
  }
  return out;
}

}  // namespace tl::responses
