#!/usr/bin/env python3
"""label_components.py DATASET LABELS...: how a label set ranks a dataset's behaviour components.

For each preference dataset (plare label's output folder: pairs.npy, labels.npy) over a
plare dataset with a behaviour mixture (behaviour.npy: the component of each step;
episode_starts.npy; success.npy; the manifest's generator.components), prints:
- of the decided pairs whose two episodes differ in success, how often the successful one is
  preferred;
- per pair of different components, how often the first (in the mixture's order) is preferred.
Python's standard library only (no numpy): the .npy reader below reads the little-endian,
C-order arrays plare writes. Used for issue 14 (examples/docs/mujoco.md, "sweep3").
"""
import array
import ast
import collections
import json
import struct
import sys

TYPES = {'<f4': 'f', '<f8': 'd', '<i8': 'q', '<i4': 'i', '|u1': 'B', '<u8': 'Q', '|i1': 'b'}


def load(path):
    """A .npy file's values (flat) and shape."""
    with open(path, 'rb') as f:
        if f.read(6) != b'\x93NUMPY':
            sys.exit(f'{path}: not a .npy file')
        major = f.read(2)[0]
        size = struct.unpack('<H' if major == 1 else '<I', f.read(2 if major == 1 else 4))[0]
        header = ast.literal_eval(f.read(size).decode('latin1'))
        if header.get('fortran_order'):
            sys.exit(f'{path}: Fortran order is not read here')
        if header['descr'] not in TYPES:
            sys.exit(f"{path}: dtype {header['descr']} is not read here")
        values = array.array(TYPES[header['descr']])
        values.frombytes(f.read())
    return values, header['shape']


def main():
    if len(sys.argv) < 3:
        sys.exit(__doc__)
    ds, label_dirs = sys.argv[1], sys.argv[2:]
    manifest = json.load(open(f'{ds}/manifest.json'))
    specs = [c['spec'] for c in manifest['generator']['components']]
    behaviour, _ = load(f'{ds}/behaviour.npy')
    success, _ = load(f'{ds}/success.npy')
    bounds, _ = load(f'{ds}/episode_starts.npy')  # episodes + 1 entries: the last is the end
    starts, ends = list(bounds)[:-1], list(bounds)[1:]
    component = [int(behaviour[s]) for s in starts]
    succeeded = [max(success[s:e]) > 0 for s, e in zip(starts, ends)]
    for labels_dir in label_dirs:
        pairs, shape = load(f'{labels_dir}/pairs.npy')  # (first episode, start, length, second ...)
        labels, _ = load(f'{labels_dir}/labels.npy')  # 0: first, 1: second, -1: equal
        if shape[1] != 6:
            sys.exit(f'{labels_dir}/pairs.npy: expected 6 columns, got {shape}')
        by_pair = collections.defaultdict(lambda: [0, 0])
        right = decided = 0
        for i, y in enumerate(labels):
            if y not in (0, 1):
                continue
            a, b = pairs[6 * i], pairs[6 * i + 3]
            first_wins = y == 0
            if succeeded[a] != succeeded[b]:
                decided += 1
                right += succeeded[a] if first_wins else succeeded[b]
            ca, cb = component[a], component[b]
            if ca != cb:
                key = (min(ca, cb), max(ca, cb))
                winner = ca if first_wins else cb
                by_pair[key][0] += winner == key[0]
                by_pair[key][1] += 1
        print(f'{labels_dir}: the successful episode preferred in {right}/{decided} = '
              f'{100 * right / max(decided, 1):.1f} % of the pairs with one successful episode')
        for (ca, cb), (wins, n) in sorted(by_pair.items()):
            print(f'  {specs[ca]} over {specs[cb]}: {100 * wins / n:.1f} % of {n}')


if __name__ == '__main__':
    main()
