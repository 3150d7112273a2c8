"""Many runs: jobs and their keys, sweeps, the result store, the executor (serial or Dask), compare, the thesis's claims."""
