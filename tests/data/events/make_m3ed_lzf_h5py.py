#!/usr/bin/env python3
"""Writes m3ed_lzf_h5py.h5: a tiny M3ED-layout file compressed by h5py's own
LZF filter (an encoder independent of evortho's), read by
tests/io/m3ed_test.cc (M3ed.ReadsH5pyLzfFixture), which recomputes every value
from the formulas below. Deterministic: no random numbers, so re-running the
script reproduces the same values (the file bytes may differ by h5py version).

  /usr/bin/python3 tests/data/events/make_m3ed_lzf_h5py.py tests/data/events/m3ed_lzf_h5py.h5

Layout as daniilidis-group/m3ed build_system/bag_processing/rosbag2hdf5.py
writes it (compression="lzf", no shuffle; omega/accel and ms_map_idx
uncompressed; calibration strings as Python str).
"""
import sys

import h5py
import numpy as np


def main(path):
    n = 600
    i = np.arange(n, dtype=np.int64)
    t = 500 + i * 9 + (i // 100) * 1000
    with h5py.File(path, "w") as f:
        g = f.create_group("prophesee/left")
        small = dict(compression="lzf", chunks=(128,), maxshape=(None,))
        m3ed = dict(compression="lzf", chunks=(40000,), maxshape=(None,))
        g.create_dataset("x", data=((i * 37) % 64).astype("u2"), **small)
        g.create_dataset("y", data=((i * 11) % 48).astype("u2"), **small)
        g.create_dataset("t", data=t.astype("i8"), **m3ed)
        g.create_dataset("p", data=((i * i + i // 3) % 2).astype("i1"), **m3ed)
        ms = np.searchsorted(t, np.arange(0, int(np.floor(t[-1] / 1e3))) * 1e3)
        g.create_dataset("ms_map_idx", data=ms.astype("u8"))
        calib(g, [100.5, 101.25, 31.5, 23.75], "radtan",
              [-0.125, 0.0625, 0.001, -0.002], [64, 48], np.eye(4))

        # Two 8x6 colour frames, rows repeating so that LZF compresses them.
        frames = np.zeros((2, 6, 8, 3), dtype="u1")
        for fr in range(2):
            for r in range(6):
                for ch in range(3):
                    frames[fr, r, :, ch] = (fr * 100 + (r // 2) * 10 + ch * 50) % 256
        rgb = f.create_group("ovc/rgb")
        d = rgb.create_dataset("data", data=frames, compression="lzf",
                               chunks=(1, 6, 8, 3), maxshape=(None, 6, 8, 3))
        for k in range(2):  # both chunks really are LZF-compressed
            info = d.id.get_chunk_info(k)
            assert info.filter_mask == 0 and info.size < 6 * 8 * 3, info
        ts = np.array([2000, 42000], dtype="i8")
        f.create_dataset("ovc/ts", data=ts, compression="lzf", maxshape=(None,))
        f.create_dataset("ovc/ts_map_prophesee_left_t",
                         data=np.searchsorted(t, ts).astype("u8"))
        calib(rgb, [12.0, 12.5, 3.5, 2.5], "equidistant",
              [0.01, -0.02, 0.003, -0.004], [8, 6],
              np.array([[0, -1, 0, 0.05], [1, 0, 0, -0.01],
                        [0, 0, 1, 0.002], [0, 0, 0, 1]], dtype="f8"))

        m = 40
        j = np.arange(m)
        imu = f.create_group("ovc/imu")
        imu.create_dataset("omega", data=np.stack(
            [0.001 * j, -0.002 * j, np.full(m, 0.25)], axis=1).astype("f8"))
        imu.create_dataset("accel", data=np.stack(
            [np.zeros(m), np.full(m, 9.81), -0.5 * j], axis=1).astype("f8"))
        imu.create_dataset("ts", data=(1000 + 2500 * j).astype("i8"),
                           compression="lzf", maxshape=(None,))
        imu.create_group("calib")["T_to_prophesee_left"] = np.array(
            [[1, 0, 0, 0.1], [0, 0, -1, 0.2], [0, 1, 0, -0.3], [0, 0, 0, 1]],
            dtype="f8")

        ub = f.create_group("ublox")
        ub.create_dataset("ts", data=np.array([1000, 201000], dtype="i8"),
                          compression="lzf", maxshape=(None,))
        ub.create_dataset("fix", data=np.array(
            [[39.95, -75.19, 20.5], [39.9501, -75.1901, 20.75]], dtype="f8"),
            compression="lzf", maxshape=(None, 3))
        ub.create_dataset("h_acc", data=np.array([1.5, 1.25]))
        ub.create_dataset("v_acc", data=np.array([2.5, 2.25]))
        sf = f.create_group("sf000")
        sf.create_dataset("ts", data=np.array([1000, 17000], dtype="i8"))
        sf.create_dataset("range", data=np.array([35.5, 36.0]))


def calib(group, intrinsics, model, coeffs, resolution, T):
    c = group.create_group("calib")
    c["camera_model"] = "pinhole"
    c["intrinsics"] = np.array(intrinsics)
    c["distortion_model"] = model
    c["distortion_coeffs"] = np.array(coeffs)
    c["resolution"] = np.array(resolution)
    c["T_to_prophesee_left"] = T


if __name__ == "__main__":
    main(sys.argv[1])
