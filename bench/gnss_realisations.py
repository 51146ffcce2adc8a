#!/usr/bin/python3
"""Camera-centre accuracy of `evortho build` over independent GNSS noise
realisations of one simulated flight (not a test: it takes minutes).

The simulator's receiver model (sim/sensors.cc) is re-drawn with new
seeds: 5 Hz samples of 0.6 sigma white noise plus a 0.8 sigma first-order
Gauss-Markov bias (tau 60 s), linearly interpolated to the frame times and
added to the true camera centres. Each realisation is built with the same
cached features, then compared with the truth by `evortho eval-poses`.

The floor is the flight-mean receiver error at the frames: no estimator that
only has these GNSS fixes and the images can see it (it moves the whole
block), so it bounds the centre RMSE from below.

usage: gnss_realisations.py EVORTHO PREP/rgb SEQ/truth/poses.csv WORKDIR
       [--seeds N] [--sigma-h M] [--sigma-v M] [--sensor events] [-- build args]
"""
import argparse, csv, math, os, random, re, shutil, subprocess, sys


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument('evortho'); ap.add_argument('frames'); ap.add_argument('truth'); ap.add_argument('work')
    ap.add_argument('--seeds', type=int, default=10)
    ap.add_argument('--sigma-h', type=float, default=0.02)
    ap.add_argument('--sigma-v', type=float, default=0.03)
    ap.add_argument('--tau', type=float, default=60.0)
    ap.add_argument('--rate', type=float, default=5.0)
    ap.add_argument('--sensor', default='events')
    ap.add_argument('--crs', default='EPSG:32618', help='CRS of the truth easting/northing')
    argv = sys.argv[1:]
    extra = argv[argv.index('--') + 1:] if '--' in argv else []
    a = ap.parse_args(argv[:argv.index('--')] if '--' in argv else argv)

    times = {r['file']: float(r['t']) for r in csv.DictReader(open(os.path.join(a.frames, 'frames.csv')))}
    truth = {}
    for r in csv.DictReader(open(a.truth)):
        if r['sensor'] == a.sensor:
            truth[round(float(r['t']), 4)] = [float(r['easting']), float(r['northing']), float(r['up'])]
    names = sorted(times)
    centres = [truth[round(times[f], 4)] for f in names]
    t0 = min(times.values()) - 1; t1 = max(times.values()) + 1
    os.makedirs(a.work, exist_ok=True)
    features = None
    rows = []
    print('seed  receiver_cm  floor_cm  centre_rmse_cm  rotation_median_deg  registered')
    for seed in range(1, a.seeds + 1):
        rng = random.Random(seed)
        n = int((t1 - t0) * a.rate) + 2
        phi = math.exp(-1.0 / (a.rate * a.tau)); q = math.sqrt(1 - phi * phi)
        sig = [a.sigma_h, a.sigma_h, a.sigma_v]
        bias = [rng.gauss(0, 1) for _ in range(3)]
        grid = []
        for k in range(n):
            if k: bias = [phi * b + q * rng.gauss(0, 1) for b in bias]
            grid.append([(0.6 * rng.gauss(0, 1) + 0.8 * b) * s for b, s in zip(bias, sig)])
        errs = []
        for f in names:
            x = (times[f] - t0) * a.rate; k = int(x); w = x - k
            errs.append([(1 - w) * grid[k][i] + w * grid[k + 1][i] for i in range(3)])
        meas = [[c[i] + e[i] for i in range(3)] for c, e in zip(centres, errs)]
        inp = ''.join('%.4f %.4f %.4f\n' % tuple(m) for m in meas)
        out = subprocess.run(['gdaltransform', '-s_srs', a.crs, '-t_srs', 'EPSG:4326'], input=inp,
                             capture_output=True, text=True, check=True).stdout.split('\n')
        d = os.path.join(a.work, 'seed%02d' % seed); fr = os.path.join(d, 'frames')
        shutil.rmtree(d, ignore_errors=True); os.makedirs(fr)
        for f in os.listdir(a.frames):
            if f != 'geo.csv': os.symlink(os.path.abspath(os.path.join(a.frames, f)), os.path.join(fr, f))
        with open(os.path.join(fr, 'geo.csv'), 'w', newline='') as g:
            w = csv.writer(g); w.writerow(['file', 'lat', 'lon', 'alt', 'h_acc', 'v_acc'])
            for f, line in zip(names, out):
                lon, lat, alt = line.split()
                w.writerow([f, lat, lon, alt, a.sigma_h, a.sigma_v])
        work = os.path.join(d, 'work'); os.makedirs(work)
        if features: shutil.copytree(features, os.path.join(work, 'features'))
        with open(os.path.join(d, 'build.log'), 'w') as log:
            subprocess.run([a.evortho, 'build', fr, '-o', os.path.join(d, 'm.tif'), '--work', work,
                            '--resolution', '1'] + extra, stdout=log, stderr=subprocess.STDOUT, check=True)
        features = features or os.path.join(work, 'features')
        ev = subprocess.run([a.evortho, 'eval-poses', fr, '-e', os.path.join(work, 'poses.csv'), '-t', a.truth,
                             '--sensor', a.sensor], capture_output=True, text=True, check=True).stdout
        m = re.search(r'(\d+)/(\d+) images compared: centre RMSE ([0-9.e-]+) m.*rotation median ([0-9.e-]+) deg', ev)
        reg = sum(1 for r in csv.DictReader(open(os.path.join(work, 'poses.csv'))) if r['source'] == 'sfm')
        rx = math.sqrt(sum(sum(x * x for x in e) for e in errs) / len(errs))
        mean = [sum(e[i] for e in errs) / len(errs) for i in range(3)]
        floor = math.sqrt(sum(x * x for x in mean))
        rows.append((seed, rx, floor, float(m.group(3)), float(m.group(4)), reg))
        print('%4d  %11.2f  %8.2f  %14.2f  %19.4f  %d/%d' % (seed, 100 * rx, 100 * floor, 100 * float(m.group(3)),
                                                          float(m.group(4)), reg, len(names)), flush=True)
    med = lambda v: sorted(v)[len(v) // 2] if len(v) % 2 else 0.5 * sum(sorted(v)[len(v) // 2 - 1:len(v) // 2 + 1])
    print('median  %9.2f  %8.2f  %14.2f  %19.4f' % tuple([100 * med([r[i] for r in rows]) for i in (1, 2, 3)] +
                                                        [med([r[4] for r in rows])]))
    print('rms     %9.2f  %8.2f  %14.2f' % tuple(100 * math.sqrt(sum(r[i] ** 2 for r in rows) / len(rows)) for i in (1, 2, 3)))


if __name__ == '__main__':
    main()
