// EXIF and DJI XMP metadata of an image, read through GDAL's JPEG/TIFF
// drivers (EXIF_* metadata items and the xml:XMP domain).
#pragma once

#include <optional>
#include <string>

#include "core/attitude.h"
#include "core/camera.h"
#include "core/geodesy.h"

namespace evortho {

struct ExifInfo {
  int width = 0, height = 0;  // pixel size of the image file
  // Raster bands of the file (alpha included) and bits per sample of band 1
  // (8 or 16; 0 = another type), from the header alone.
  int bands = 0;
  int bits_per_sample = 0;
  std::string make, model;
  std::optional<double> t_s;  // DateTimeOriginal as seconds since epoch (UTC assumed)

  std::optional<Geodetic> gps;  // GPSLatitude/Longitude/Altitude
  // Claimed accuracy (m, 1 sigma) when the file states it: EXIF
  // GPSHPositioningError, DJI RTK XMP RtkStdLon/RtkStdLat (horizontal, the
  // larger) and RtkStdHgt (vertical).
  std::optional<double> gps_h_acc_m, gps_v_acc_m;
  std::optional<double> focal_length_mm;
  std::optional<double> focal_length_35mm;
  std::optional<double> focal_plane_x_res;  // pixels per unit
  std::optional<int> focal_plane_unit;      // 2 inch, 3 cm, 4 mm, 5 um

  // DJI XMP (drone-dji:...), degrees in DJI's NED ground frame: yaw
  // clockwise from north, pitch positive up (-90 = nadir), roll positive
  // right side down, intrinsic z-y-x (core/attitude.h).
  std::optional<double> relative_altitude_m;
  // The camera: GimbalYaw/Pitch/RollDegree (roll 0 when absent; the yaw
  // falls back to FlightYawDegree when only the pitch is written).
  std::optional<Attitude> gimbal;
  // The aircraft body: FlightYaw/Pitch/RollDegree. Not the camera's
  // attitude (the gimbal holds the camera level and may turn it), kept for
  // diagnostics.
  std::optional<Attitude> flight;
};

// Reads the metadata; throws evortho::Error if the file cannot be opened.
ExifInfo ReadExif(const std::string& path);

// Focal length in pixels from EXIF: FocalLength with FocalPlaneXResolution
// (preferred, exact for the stored image size), else FocalLengthIn35mmFormat
// (36 mm film width). Empty when neither is present.
std::optional<double> FocalLengthPixels(const ExifInfo& exif);

// Parses EXIF rationals "(30) (10) (16.404)" as degrees-minutes-seconds.
std::optional<double> ParseExifDms(const std::string& value);
// Parses "(317.3)" or "317.3".
std::optional<double> ParseExifNumber(const std::string& value);

}  // namespace evortho
