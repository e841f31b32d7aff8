#!/usr/bin/env python3
"""pandas.read_csv on the bytes `cargo bench -- csv` parses, for the README's side-by-side figure.

    QUADID_BENCH_CSV=/tmp/big.csv cargo bench --bench fits -- csv
    python3 benches/pandas_csv.py /tmp/big.csv        (needs `pip install pandas`)

Prints the median and fastest of 10 reads (pandas' default C parser, one thread) and checks that
the table has the bench's 760 000 rows and 7 columns.
"""
import statistics
import sys
import time

import pandas as pd

path = sys.argv[1] if len(sys.argv) > 1 else "/tmp/big.csv"
times = []
for _ in range(10):
    start = time.perf_counter()
    table = pd.read_csv(path)
    times.append(time.perf_counter() - start)
if table.shape != (760_000, 7):
    sys.exit(f"{path}: {table.shape[0]} rows and {table.shape[1]} columns, not the bench's 760 000 and 7")
print(f"pandas {pd.__version__} read_csv: median {statistics.median(times) * 1e3:.1f} ms, "
      f"fastest {min(times) * 1e3:.1f} ms")
