#include "core/scene.h"

#include <atomic>

#include "core/error.h"

namespace volscope {

Scene::Scene(std::shared_ptr<const Volume> volume, TransferFunction transferFunction, Material m)
    : material(m), volume_(std::move(volume)) {
    VS_CHECK(volume_ != nullptr);
    setTransferFunction(std::move(transferFunction));
}

void Scene::setTransferFunction(TransferFunction transferFunction) {
    transferFunction_ = std::move(transferFunction);
    const ValueRange range = volume_->range();
    const double unit = transferFunction_.unitDistance > 0.0 ? transferFunction_.unitDistance
                                                             : volume_->geometry().smallestSpacing();
    // The gradient axis spans the volume's largest grid gradient; only TFs that use gradients pay for the stats.
    const double gradientMax = transferFunction_.usesGradient() ? volume_->stats().maxGradientMagnitude : 0.0;
    table_ = rasterize(transferFunction_, range.min, range.max, gradientMax, unit);
    static std::atomic<std::uint64_t> lastRevision{0};
    revision_ = ++lastRevision;
}

void Scene::indexBox(glm::dvec3& boxMin, glm::dvec3& boxMax) const {
    boxMin = volume_->geometry().boxMinIndex();
    boxMax = volume_->geometry().boxMaxIndex();
    if (crop) {
        boxMin = glm::max(boxMin, crop->minIndex);
        boxMax = glm::min(boxMax, crop->maxIndex);
    }
}

}  // namespace volscope
