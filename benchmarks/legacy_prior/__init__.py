"""celproxy's prior fit as it was before issue 13 (commit 3d338ee), kept unchanged as the baseline of
``benchmarks/bench_prior_fit.py``: its known-camera registration, its time warp and its view search.
Only the imports are rewritten (``celproxy.X`` for the modules that did not change). Not part of the
package; nothing but the benchmark imports it."""
