#!/usr/bin/env python3
"""label_components.py [--changed] DATASET LABELS...: how label sets rank a dataset's components.

For each preference dataset (plare label's output folder: pairs.npy, labels.npy) over a
plare dataset with a behaviour mixture (behaviour.npy: the component of each step;
episode_starts.npy; success.npy; the manifest's generator.components), prints:
- of the decided pairs whose two episodes differ in success, how often the successful one is
  preferred;
- per pair of different components, how often the first (in the mixture's order) is preferred.
With --changed and two label sets over the same pairs (the same seed and sampler), prints how
many labels differ between them, per pair of components (the best-of-5 value against one
rollout: examples/experiments/RESULTS.md, plate-slide).
Python's standard library only (no numpy): the .npy reader below reads the little-endian,
C-order arrays plare writes. Used for issue 14 (examples/docs/mujoco.md, "sweep3").
"""
import array
import ast
import collections
import json
import signal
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


def changed(specs, component, first_dir, second_dir):
    """How many labels of two label sets over the same pairs differ, per pair of components."""
    pairs, shape = load(f'{first_dir}/pairs.npy')
    other_pairs, other_shape = load(f'{second_dir}/pairs.npy')
    if shape != other_shape or list(pairs) != list(other_pairs):
        sys.exit(f'{first_dir} and {second_dir}: not the same pairs (pairs.npy differ)')
    first, _ = load(f'{first_dir}/labels.npy')
    second, _ = load(f'{second_dir}/labels.npy')
    by_pair = collections.defaultdict(lambda: [0, 0])
    for i, (x, y) in enumerate(zip(first, second)):
        ca, cb = sorted((component[pairs[6 * i]], component[pairs[6 * i + 3]]))
        by_pair[(ca, cb)][0] += x != y
        by_pair[(ca, cb)][1] += 1
    total = sum(n for _, n in by_pair.values())
    differ = sum(d for d, _ in by_pair.values())
    print(f'{first_dir} -> {second_dir}: {differ} of {total} labels differ ({100 * differ / total:.1f} %)')
    for (ca, cb), (d, n) in sorted(by_pair.items(), key=lambda item: -item[1][1]):
        print(f'  {specs[ca]} vs {specs[cb]}: {d} of {n} ({100 * d / n:.1f} %)')


def main():
    compare = len(sys.argv) > 1 and sys.argv[1] == '--changed'
    args = sys.argv[2:] if compare else sys.argv[1:]
    if len(args) < (3 if compare else 2):
        sys.exit(__doc__)
    ds, label_dirs = args[0], args[1:]
    manifest = json.load(open(f'{ds}/manifest.json'))
    specs = [c['spec'] for c in manifest['generator']['components']]
    behaviour, _ = load(f'{ds}/behaviour.npy')
    success, _ = load(f'{ds}/success.npy')
    bounds, _ = load(f'{ds}/episode_starts.npy')  # episodes + 1 entries: the last is the end
    starts, ends = list(bounds)[:-1], list(bounds)[1:]
    component = [int(behaviour[s]) for s in starts]
    succeeded = [max(success[s:e]) > 0 for s, e in zip(starts, ends)]
    if compare:
        if len(label_dirs) != 2:
            sys.exit('label_components.py --changed DATASET FIRST SECOND: two label sets')
        changed(specs, component, *label_dirs)
        return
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
    signal.signal(signal.SIGPIPE, signal.SIG_DFL)  # quiet under `| head`, like a C tool
    main()
