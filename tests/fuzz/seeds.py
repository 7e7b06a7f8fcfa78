#!/usr/bin/python3
# SPDX-License-Identifier: MIT
"""Seeds written by numpy and h5py (Debian's python3-numpy, python3-h5py) for the fuzz
targets npy, manifest, npz and hdf5: `seeds.py DIR` adds them to DIR/<target>/ next to the
ones plare_fuzz_seeds writes. Files numpy writes that plare refuses (Fortran order, big-endian,
an object array, format 2.0 with a long header) are seeds too: the refusal paths are fuzzed.
Without numpy or h5py it writes what it can and says what it skipped."""
import io, os, sys

out = sys.argv[1]
count = 0


def seed(target, name, data):
    global count
    os.makedirs(os.path.join(out, target), exist_ok=True)
    with open(os.path.join(out, target, name), 'wb') as f:
        f.write(data)
    count += 1


try:
    import numpy as np
except ImportError:
    np = None
    print('seeds.py: numpy not found, npy/npz seeds from numpy skipped')

if np is not None:
    def npy(a, version=None):
        b = io.BytesIO()
        if version is None:
            np.save(b, a)
        else:
            np.lib.format.write_array(b, a, version=version)
        return b.getvalue()
    seed('npy', 'np_f4_2x3', npy(np.arange(6, dtype=np.float32).reshape(2, 3)))
    seed('npy', 'np_f8_3d', npy(np.linspace(0, 1, 8).reshape(2, 2, 2)))
    seed('npy', 'np_i8', npy(np.array([1, -2, 3], dtype=np.int64)))
    seed('npy', 'np_bool', npy(np.array([True, False, True])))
    seed('npy', 'np_u1', npy(np.array([255, 0], dtype=np.uint8)))
    seed('npy', 'np_scalar', npy(np.float64(2.5)))
    seed('npy', 'np_empty', npy(np.zeros((0, 4), dtype=np.float32)))
    seed('npy', 'np_fortran', npy(np.asfortranarray(np.arange(6.0).reshape(2, 3))))
    seed('npy', 'np_big_endian', npy(np.arange(3, dtype='>f8')))
    seed('npy', 'np_v2', npy(np.arange(4, dtype=np.float32), version=(2, 0)))
    seed('npy', 'np_v3', npy(np.arange(4, dtype=np.int32), version=(3, 0)))
    seed('npy', 'np_f2', npy(np.arange(3, dtype=np.float16)))

    def npz(compressed, **arrays):
        b = io.BytesIO()
        (np.savez_compressed if compressed else np.savez)(b, **arrays)
        return b.getvalue()
    N, L = 2, 4
    cpl = dict(obs=np.arange(N * L * 3, dtype=np.float32).reshape(N, L, 3) / 4,
               action=(np.arange(N * L * 2).reshape(N, L, 2) % 5 / 10.0).astype(np.float32),
               reward=np.zeros((N, L), dtype=np.float32),
               timestep=np.tile(np.arange(L), (N, 1)).astype(np.float32),
               done=np.zeros(N, dtype=np.float32), discount=np.ones(N, dtype=np.float32),
               rl_sum=np.array([1.0, 2.0], dtype=np.float32), vlm_label=np.array([1]))
    seed('npz', 'np_cpl_compressed.npz', npz(True, **cpl))
    seed('npz', 'np_cpl_stored.npz', npz(False, **cpl))
    nested = dict(cpl)
    o = nested.pop('obs')
    nested['obs.pos'] = o[:, :, :2]
    nested['obs.goal'] = o[:, :, 2:]
    seed('npz', 'np_cpl_nested.npz', npz(True, **nested))
    seed('npz', 'np_misc.npz', npz(False, a=np.arange(3), b=np.eye(2, dtype=np.float32)))

try:
    import h5py
except ImportError:
    h5py = None
    print('seeds.py: h5py not found, HDF5 seeds from h5py skipped')

if h5py is not None and np is not None:
    def h5(write):
        b = io.BytesIO()
        with h5py.File(b, 'w') as f:
            write(f)
        return b.getvalue()

    def minari(f):
        for i, T in enumerate([3, 2]):
            g = f.create_group('episode_%d' % i)
            g.attrs['id'] = i
            g.attrs['total_steps'] = T
            g['observations'] = np.arange((T + 1) * 2, dtype=np.float32).reshape(T + 1, 2)
            g['actions'] = np.arange(T, dtype=np.float32).reshape(T, 1) / 4
            g['rewards'] = np.arange(T, dtype=np.float64)
            g['terminations'] = np.array([False] * (T - 1) + [True])
            g['truncations'] = np.zeros(T, dtype=bool)
            inf = g.create_group('infos')
            inf['success'] = np.array([False] * (T - 1) + [True])

    def d4rl(f):
        f['observations'] = np.arange(8, dtype=np.float32).reshape(4, 2)
        f['actions'] = np.arange(4, dtype=np.float32).reshape(4, 1) / 10
        f['rewards'] = np.arange(4, dtype=np.float32)
        f['terminals'] = np.array([0, 1, 0, 0], dtype=bool)
        f['timeouts'] = np.array([0, 0, 0, 1], dtype=bool)
        f['next_observations'] = np.arange(2, 10, dtype=np.float32).reshape(4, 2)
    seed('hdf5', 'h5py_minari.hdf5', h5(minari))
    seed('hdf5', 'h5py_d4rl.hdf5', h5(d4rl))

print('seeds.py: %d seeds in %s' % (count, out))
