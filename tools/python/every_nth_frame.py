#!/usr/bin/python3
"""Keep every N-th frame of a mend CSV recording: the same motion at rate / N;
with --reverse, in reverse order (the same poses, played backwards).

How the README's lower-rate accuracy figures were made, from a complete
recording (no gaps; `mend fill` passes observed values through bit for bit):

  mend fill ../shared/data/HDM_mm_01-02_03_120.c3d hdm.csv --method stream
  python3 tools/python/every_nth_frame.py hdm.csv hdm60.csv 2
  mend eval hdm60.csv --protocol all --seeds 3 --method stream,pca --lookahead-ms 250

A recording played backwards is a motion the engine's defaults were not chosen
on: a causal engine predicts from the other side of every pose (the README's
reversed figures):

  python3 tools/python/every_nth_frame.py hdm.csv hdm_reversed.csv 1 --reverse

The CSV layout is mend's own (client/csv.h): a header row, then one row per
frame whose first two columns are the 1-based frame number and the time in
seconds. Both are rewritten so the frames stay evenly spaced from 1 / rate.
"""
import sys


def main(argv):
    reverse = "--reverse" in argv[4:]
    if len(argv) != (5 if reverse else 4):
        sys.stderr.write("usage: every_nth_frame.py IN.csv OUT.csv N [--reverse]\n")
        return 2
    src, dst, n_text = argv[1], argv[2], argv[3]
    try:
        n = int(n_text)
    except ValueError:
        n = 0
    if n < 1:
        sys.stderr.write("every_nth_frame.py: N must be an integer >= 1\n")
        return 2
    try:
        with open(src, encoding="utf-8") as f:
            lines = f.read().splitlines()
    except (OSError, UnicodeDecodeError) as e:
        sys.stderr.write("every_nth_frame.py: cannot read %s as text: %s\n" % (src, e))
        return 1
    if len(lines) < 3:
        sys.stderr.write("every_nth_frame.py: %s has fewer than 2 frames\n" % src)
        return 1
    header, rows = lines[0], lines[1:]
    if not header.startswith("frame,time,"):
        sys.stderr.write("every_nth_frame.py: %s is not a mend CSV (header %r)\n" % (src, header[:40]))
        return 1
    try:
        t0 = float(rows[0].split(",", 2)[1])
        t1 = float(rows[1].split(",", 2)[1])
    except (IndexError, ValueError):
        sys.stderr.write("every_nth_frame.py: %s: no time in the second column\n" % src)
        return 1
    if not t1 > t0:
        sys.stderr.write("every_nth_frame.py: %s: times do not increase\n" % src)
        return 1
    period = (t1 - t0) * n
    out = [header]
    for k, row in enumerate(rows[::-n] if reverse else rows[::n]):
        fields = row.split(",")
        fields[0] = str(k + 1)
        fields[1] = repr(t0 + k * period)
        out.append(",".join(fields))
    with open(dst, "w", encoding="utf-8") as f:
        f.write("\n".join(out) + "\n")
    sys.stderr.write("%d of %d frames, %.6g Hz -> %.6g Hz\n" %
                     (len(out) - 1, len(rows), 1.0 / (t1 - t0), 1.0 / period))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
