// mmm_eig.cpp - the only place that includes Eigen. Every entry point catches everything.
#include "mmm_eig.h"

#include <Eigen/Dense>

extern "C" {

mmm_status_t mmm_eig_sym_dense(const double *a, uint32_t n, double *evals, double *evecs)
{
    try {
        if (!a || !evals || n == 0)
            return MMM_E_INVAL;
        Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>> A(a, n, n);
        Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(A);
        if (es.info() != Eigen::Success)
            return MMM_E_BACKEND;
        for (uint32_t i = 0; i < n; i++)
            evals[i] = es.eigenvalues()(i);
        if (evecs)
            for (uint32_t i = 0; i < n; i++)
                for (uint32_t k = 0; k < n; k++)
                    evecs[(size_t)i * n + k] = es.eigenvectors()(i, k);
        return MMM_OK;
    } catch (...) {
        return MMM_E_BACKEND;
    }
}

mmm_status_t mmm_eig_lstsq(const double *a, uint32_t m, uint32_t n, const double *b, double *x)
{
    try {
        if (!a || !b || !x || n == 0 || m < n)
            return MMM_E_INVAL;
        Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>> A(a, m, n);
        Eigen::Map<const Eigen::VectorXd> B(b, m);
        Eigen::VectorXd X = A.colPivHouseholderQr().solve(B);
        for (uint32_t i = 0; i < n; i++)
            x[i] = X(i);
        return MMM_OK;
    } catch (...) {
        return MMM_E_BACKEND;
    }
}

} // extern "C"
