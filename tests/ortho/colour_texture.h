// A deterministic multi-scale colour noise texture (8-bit BGR, levels
// 20..235) for the evaluation tests.
#pragma once

#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

namespace evortho::testing {

inline cv::Mat ColourNoiseTexture(cv::Size size, unsigned seed) {
  cv::RNG rng(seed);
  std::vector<cv::Mat> ch;
  for (int c = 0; c < 3; ++c) {
    cv::Mat acc = cv::Mat::zeros(size, CV_32F);
    for (double sigma : {1.5, 3.0, 9.0}) {
      cv::Mat n(size, CV_32F);
      rng.fill(n, cv::RNG::NORMAL, 0, 1);
      cv::GaussianBlur(n, n, {0, 0}, sigma);
      cv::normalize(n, n, 0, 1, cv::NORM_MINMAX);
      acc += n;
    }
    cv::normalize(acc, acc, 20, 235, cv::NORM_MINMAX);
    cv::Mat u8;
    acc.convertTo(u8, CV_8U);
    ch.push_back(u8);
  }
  cv::Mat out;
  cv::merge(ch, out);
  return out;
}

}  // namespace evortho::testing
