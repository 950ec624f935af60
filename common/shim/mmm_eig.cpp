// mmm_eig.cpp - the only place that includes Eigen. Every entry point catches everything.
#include "mmm_eig.h"

#include <Eigen/Dense>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <vector>

#include <Spectra/SymEigsSolver.h>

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

/* ---- spectral ------------------------------------------------------------------------ */

namespace {

// y = D^-1/2 (W + (tau/n) 1 1^T) D^-1/2 x, W in CSR form.
class SpectralOp
{
public:
    using Scalar = double;
    SpectralOp(uint32_t n, const uint32_t *off, const uint32_t *nbr, const double *w, double tau)
        : n_(n), off_(off), nbr_(nbr), w_(w), tau_(tau), dinv_(n), tmp_(n)
    {
        for (uint32_t i = 0; i < n; i++) {
            double d = tau;
            for (uint32_t a = off[i]; a < off[i + 1]; a++)
                d += w[a];
            dinv_[i] = d > 0 ? 1.0 / std::sqrt(d) : 0.0;
        }
    }
    Eigen::Index rows() const { return n_; }
    Eigen::Index cols() const { return n_; }
    void perform_op(const double *x, double *y) const
    {
        double s = 0;
        for (uint32_t i = 0; i < n_; i++) {
            tmp_[i] = dinv_[i] * x[i];
            s += tmp_[i];
        }
        double r = tau_ / (double)n_ * s;
        for (uint32_t i = 0; i < n_; i++) {
            double acc = r;
            for (uint32_t a = off_[i]; a < off_[i + 1]; a++)
                acc += w_[a] * tmp_[nbr_[a]];
            y[i] = dinv_[i] * acc;
        }
    }

private:
    uint32_t n_;
    const uint32_t *off_, *nbr_;
    const double *w_;
    double tau_;
    std::vector<double> dinv_;
    mutable std::vector<double> tmp_;
};

} // namespace

mmm_status_t mmm_eig_spectral_embed(uint32_t n, const uint32_t *off, const uint32_t *nbr,
                                    const double *w, uint32_t k, double tau, uint32_t max_iter,
                                    double tol, double *vecs, double *evals, uint32_t *out_nconv)
{
    try {
        if (!off || !vecs || !out_nconv || n < 2 || k == 0 || k >= n || !(tau >= 0) ||
            (off[n] > 0 && (!nbr || !w)))
            return MMM_E_INVAL;
        *out_nconv = 0;
        SpectralOp op(n, off, nbr, w, tau);
        Eigen::Index ncv = std::min<Eigen::Index>((Eigen::Index)n, 2 * (Eigen::Index)k + 20);
        if (ncv <= (Eigen::Index)k)
            ncv = std::min<Eigen::Index>((Eigen::Index)n, (Eigen::Index)k + 1);
        if (ncv <= (Eigen::Index)k)
            return MMM_E_INVAL;
        Spectra::SymEigsSolver<SpectralOp> eigs(op, (Eigen::Index)k, ncv);
        eigs.init();
        Eigen::Index nconv = eigs.compute(Spectra::SortRule::LargestAlge,
                                          max_iter ? (Eigen::Index)max_iter : 1000,
                                          tol > 0 ? tol : 1e-8, Spectra::SortRule::LargestAlge);
        std::memset(vecs, 0, sizeof(double) * (size_t)n * k);
        if (evals)
            for (uint32_t j = 0; j < k; j++)
                evals[j] = 0.0;
        if (nconv > 0) {
            Eigen::VectorXd ev = eigs.eigenvalues();
            Eigen::MatrixXd V = eigs.eigenvectors();
            for (Eigen::Index j = 0; j < V.cols() && j < (Eigen::Index)k; j++) {
                if (evals)
                    evals[j] = ev(j);
                for (uint32_t i = 0; i < n; i++)
                    vecs[(size_t)i * k + (size_t)j] = V(i, j);
            }
            *out_nconv = (uint32_t)std::min<Eigen::Index>(V.cols(), (Eigen::Index)k);
        }
        return MMM_OK;
    } catch (...) {
        return MMM_E_BACKEND;
    }
}

/* ---- end spectral -------------------------------------------------------------------- */

} // extern "C"
