// What every renderer draws: one volume, one transfer function (and its rasterised table), the material and
// lights that shade it, an optional crop box, and the background. Renderers read a Scene; they own no policy.
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <vector>

#include "core/optics.h"
#include "core/sampling.h"
#include "core/transfer_function.h"
#include "core/volume.h"

namespace volscope {

// An axis-aligned crop in index space (voxel centres at integers), intersected with the volume box.
struct CropBox {
    glm::dvec3 minIndex{-0.5};
    glm::dvec3 maxIndex{0.0};
};

// A clipping plane in patient space (LPS, mm), as 3D Slicer's and ParaView's: a point on it and a normal; the
// half-space the normal points into, dot(x - point, normal) >= 0, is kept and the other half is cut away.
struct ClipPlane {
    glm::dvec3 point{0.0};
    glm::dvec3 normal{0.0, 0.0, 1.0};
    bool operator==(const ClipPlane&) const = default;
};
// As many as a GL implementation must offer in gl_ClipDistance (GL_MAX_CLIP_DISTANCES is at least 8), and as
// 3D Slicer's six-plane clipping offers.
inline constexpr int kMaxClipPlanes = 6;

// Sort-last rendering (core/volume_brick.h, src/distributed/): the scene's volume is one brick of a larger volume,
// and a renderer takes exactly the samples of the whole volume's rays that fall in the brick's cells, on the whole
// ray's sample grid, into a premultiplied image with no background (the compositor adds it).
struct SceneBrick {
    VolumeGeometry whole;           // the whole volume's: rays, the box and the sample grid are its
    glm::ivec3 first{0};            // whole index of the brick volume's voxel (0,0,0)
    glm::dvec3 ownMin{0.0}, ownMax{0.0};  // whole index space: the samples this brick takes, ownMin <= p < ownMax
    ValueRange range;               // the whole volume's value range and largest grid gradient: the TF table spans
    double maxGradientMagnitude = 0.0;  // them as it does for the whole volume
};

class Scene {
public:
    Scene(std::shared_ptr<const Volume> volume, TransferFunction transferFunction, Material material = {});

    const Volume& volume() const { return *volume_; }
    // This scene with another grid of the same data in place of the volume (a reduced-resolution level,
    // core/volume_pyramid.h), keeping the TF table and its revision: the table spans the original's value range and
    // unit distance, which hold for a level whose values are means of the original's. The crop is carried over in
    // `indexFromOriginal`'s index space.
    Scene withVolume(std::shared_ptr<const Volume> volume, const glm::dmat4& indexFromOriginal) const;
    const std::shared_ptr<const Volume>& sharedVolume() const { return volume_; }

    const TransferFunction& transferFunction() const { return transferFunction_; }
    // Re-rasterises the table and gives it a new revision, so renderers re-upload the table and nothing else.
    void setTransferFunction(TransferFunction transferFunction);
    const TfTable& tfTable() const { return table_; }
    // Unique in the process for every table ever rasterised (one counter for all scenes), so that a renderer that
    // keeps the revision it uploaded can never mistake another scene's table for it, even when that scene sits at
    // the address of one that is gone and its table's storage was allocated where the old one's was.
    std::uint64_t transferFunctionRevision() const { return revision_; }
    // The slab thickness (mm) the TF's opacities are stated for: the TF's own, or the smallest voxel spacing.
    double unitDistance() const { return table_.unitDistance; }

    // The region rays see, in index space: the volume box, intersected with the crop box when there is one.
    void indexBox(glm::dvec3& boxMin, glm::dvec3& boxMax) const;
    // The region rays see: indexBox cut by the clip planes, carried into index space (of the whole volume for a
    // brick). Every renderer that clips takes its rays' intervals from here (RayRegion::intersect).
    RayRegion rayRegion() const;

    // The volume as one brick of a larger one (SceneBrick); re-rasterises the TF table over the whole one's range.
    void setBrick(const SceneBrick& brick);
    // The value range and largest grid gradient that the TF table and the shading span in place of the volume's own,
    // with the volume's own index space kept: a brick rendered as a volume of its own by a renderer that knows no
    // SceneBrick (shear-warp on ranks, cropped to the brick's cells) looks as the whole volume does.
    void setSpan(const ValueRange& range, double maxGradientMagnitude);
    const std::optional<SceneBrick>& brick() const { return brick_; }
    // The largest grid gradient magnitude of the volume (of the whole volume for a brick).
    double maxGradientMagnitude() const;
    // That of the span (setSpan, setBrick) when the scene has one; otherwise maxGradientMagnitude() is the volume's
    // own, which a renderer may bound without its statistics (a pass over every voxel's gradient).
    std::optional<double> spanMaxGradientMagnitude() const {
        return span_ ? std::optional<double>(span_->maxGradientMagnitude) : std::nullopt;
    }

    Material material;
    std::vector<Light> lights{Light{}};  // a white headlight
    glm::dvec3 background{0.0};
    std::optional<CropBox> crop;
    std::vector<ClipPlane> clipPlanes;  // at most kMaxClipPlanes, each with a non-zero normal

private:
    std::shared_ptr<const Volume> volume_;
    TransferFunction transferFunction_;
    TfTable table_;
    std::uint64_t revision_ = 0;
    std::optional<SceneBrick> brick_;
    struct Span {
        ValueRange range;
        double maxGradientMagnitude = 0.0;
    };
    std::optional<Span> span_;  // set by setBrick and setSpan
};

}  // namespace volscope
