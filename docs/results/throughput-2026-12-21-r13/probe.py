"""Speed probe of the machine at this moment: a pure-Python loop and a numpy matmul, fixed work."""
import time, numpy as np
t=time.perf_counter(); s=0
for i in range(3_000_000): s+=i
py=time.perf_counter()-t
a=np.random.default_rng(0).random((256,256)); t=time.perf_counter()
for _ in range(200): a@a
mm=time.perf_counter()-t
print(f"probe py_loop_s={py:.3f} matmul_s={mm:.3f}")
