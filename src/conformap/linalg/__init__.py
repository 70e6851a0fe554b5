"""Linear algebra: the cotangent Laplacian, the factorisations and solves, heat geodesics."""
