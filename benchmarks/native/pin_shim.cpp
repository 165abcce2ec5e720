// Pinocchio's crba and nonLinearEffects behind a C interface, for
// benchmarks/bench_pin_native.py only (not part of snake_pin).
//
// The model is rebuilt here from its joints, placements, inertias, armature and gravity
// (joint types: 0 planar, 1 revolute unbounded about z, 2 revolute about z), and the two
// algorithms are the explicit instantiations of the pin wheel's libpinocchio_default
// (PINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION), the code pin.crba and pin.nonLinearEffects run.
#include <pinocchio/multibody.hpp>
#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/rnea.hpp>

#include <string>

namespace {
struct Handle {
  pinocchio::Model model;
  pinocchio::Data* data = nullptr;
};
}  // namespace

extern "C" {

void* snake_shim_new(int n, const int* types, const int* parents, const double* placements,
                     const double* inertias, const double* armature, const double* gravity) {
  using namespace pinocchio;
  Handle* h = nullptr;
  try {
    h = new Handle();
    for (int i = 0; i < n; ++i) {
      const double* P = placements + 12 * i;  // R row-major (9), then p (3)
      Eigen::Matrix3d R;
      R << P[0], P[1], P[2], P[3], P[4], P[5], P[6], P[7], P[8];
      const SE3 M(R, Eigen::Vector3d(P[9], P[10], P[11]));
      const std::string name = "j" + std::to_string(i);
      JointIndex id;
      switch (types[i]) {
        case 0: id = h->model.addJoint(parents[i], JointModelPlanar(), M, name); break;
        case 1: id = h->model.addJoint(parents[i], JointModelRUBZ(), M, name); break;
        case 2: id = h->model.addJoint(parents[i], JointModelRZ(), M, name); break;
        default: delete h; return nullptr;
      }
      const double* I = inertias + 10 * i;  // m, c (3), Ixx Ixy Iyy Ixz Iyz Izz
      h->model.inertias[id] = Inertia(I[0], Eigen::Vector3d(I[1], I[2], I[3]),
                                      Symmetric3(I[4], I[5], I[6], I[7], I[8], I[9]));
    }
    for (int k = 0; k < h->model.nv; ++k) h->model.armature[k] = armature[k];
    h->model.gravity = Motion(Eigen::Vector3d(gravity[0], gravity[1], gravity[2]),
                              Eigen::Vector3d(gravity[3], gravity[4], gravity[5]));
    h->data = new Data(h->model);
    return h;
  } catch (...) {
    delete h;
    return nullptr;
  }
}

void snake_shim_free(void* p) {
  Handle* h = static_cast<Handle*>(p);
  delete h->data;
  delete h;
}

// M (nv x nv, row-major, both triangles, as pin.crba returns it) and nle (nv) at (q, v).
void snake_shim_crba_nle(void* p, const double* q, const double* v, double* M, double* nle) {
  using namespace pinocchio;
  Handle* h = static_cast<Handle*>(p);
  const int nq = h->model.nq, nv = h->model.nv;
  const Eigen::Map<const Eigen::VectorXd> qm(q, nq), vm(v, nv);
  const Eigen::MatrixXd& Mr = crba(h->model, *h->data, qm, Convention::WORLD);
  const Eigen::VectorXd& b = nonLinearEffects(h->model, *h->data, qm, vm);
  for (int i = 0; i < nv; ++i)
    for (int j = 0; j < nv; ++j) M[i * nv + j] = (j >= i) ? Mr(i, j) : Mr(j, i);
  for (int i = 0; i < nv; ++i) nle[i] = b[i];
}
}
