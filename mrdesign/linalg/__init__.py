"""Low-level linear algebra below everything else: BLAS/LAPACK access and thread control
(:mod:`mrdesign.linalg.blas`), sparse assembly (:mod:`mrdesign.linalg.sparse`), line
searches (:mod:`mrdesign.linalg.search`). Imports nothing of mrdesign but its settings."""
