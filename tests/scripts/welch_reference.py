"""Reference values for tests/report_stats.rs: Welch's and the paired t-test, Student-t
quantiles, computed with scipy (python3 tests/scripts/welch_reference.py; scipy >= 1.11)."""
import scipy
from scipy import stats

a = [-343.0, -180.5, -201.0, -1999.0, -155.0, -240.25, -310.0, -178.0]
b = [-160.0, -149.5, -171.0, -158.0, -190.0, -152.0, -166.5, -163.0, -149.0, -170.0]
w = stats.ttest_ind(a, b, equal_var=False)
print("scipy", scipy.__version__)
print(f"welch a b: t = {w.statistic!r}, df = {w.df!r}, p = {w.pvalue!r}")

c = [1.0, 2.0, 3.0, 4.0, 5.0]
d = [2.0, 4.0, 6.0, 8.0, 10.5]
w = stats.ttest_ind(c, d, equal_var=False)
print(f"welch c d: t = {w.statistic!r}, df = {w.df!r}, p = {w.pvalue!r}")

x = [10.0, 12.0, 9.5, 11.0, 13.0, 10.5]
y = [9.0, 11.5, 9.0, 10.0, 12.0, 10.6]
r = stats.ttest_rel(x, y)
print(f"paired x y: t = {r.statistic!r}, df = {r.df!r}, p = {r.pvalue!r}")

for q, df in [(0.975, 9.0), (0.975, 999.0), (0.995, 3.0), (0.975, 7.5)]:
    print(f"t quantile {q} df {df}: {stats.t.ppf(q, df)!r}")
