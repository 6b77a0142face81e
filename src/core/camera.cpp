#include "core/camera.h"

#include <cmath>

#include <glm/gtc/matrix_transform.hpp>

namespace volscope {

namespace {

glm::dmat3 rotation(const glm::dvec3& axis, double degrees) {
    return glm::dmat3(glm::rotate(glm::dmat4(1.0), glm::radians(degrees), glm::normalize(axis)));
}

// Orthonormal eye frame: forward (eye toward target), up, right.
struct EyeFrame {
    glm::dvec3 toEye, up, right;
};

EyeFrame eyeFrame(const Camera& c) {
    const glm::dvec3 up0 = glm::normalize(c.up);
    glm::dvec3 front0 = c.front - glm::dot(c.front, up0) * up0;
    front0 = glm::normalize(front0);
    const glm::dvec3 right0 = glm::cross(up0, front0);  // the viewer's right: forward (-front) x up
    // Azimuth turns about up; elevation tilts toward up about the turned right axis.
    const glm::dmat3 az = rotation(up0, c.azimuthDegrees);
    glm::dvec3 toEye = az * front0, right = az * right0, up = up0;
    const glm::dmat3 el = rotation(right, -c.elevationDegrees);
    toEye = el * toEye;
    up = el * up;
    const glm::dmat3 roll = rotation(toEye, c.rollDegrees);
    up = roll * up;
    right = roll * right;
    return {glm::normalize(toEye), glm::normalize(up), glm::normalize(right)};
}

}  // namespace

glm::dvec3 Camera::eye() const {
    return target + distance * eyeFrame(*this).toEye;
}

glm::dmat4 Camera::viewFromWorld() const {
    const EyeFrame f = eyeFrame(*this);
    return glm::lookAt(target + distance * f.toEye, target, f.up);
}

glm::dvec2 Camera::halfExtent(double aspect) const {
    const double halfHeight = projection == Projection::Perspective
                                  ? std::tan(glm::radians(0.5 * fieldOfViewDegrees)) / zoom
                                  : 0.5 * orthoHeight / zoom;
    return {halfHeight * aspect, halfHeight};
}

glm::dmat4 Camera::clipFromView(double aspect, double nearPlane, double farPlane) const {
    const glm::dvec2 h = halfExtent(aspect);
    if (projection == Projection::Perspective)
        return glm::frustum(-h.x * nearPlane, h.x * nearPlane, -h.y * nearPlane, h.y * nearPlane, nearPlane, farPlane);
    return glm::ortho(-h.x, h.x, -h.y, h.y, nearPlane, farPlane);
}

Ray Camera::rayThroughPixel(double x, double y, int width, int height) const {
    const double aspect = double(width) / double(height);
    const glm::dvec2 h = halfExtent(aspect);
    // Normalised device coordinates of the pixel centre; image row 0 is the top.
    const double ndcX = 2.0 * (x + 0.5) / width - 1.0;
    const double ndcY = 1.0 - 2.0 * (y + 0.5) / height;
    const glm::dmat4 worldFromViewM = worldFromView();
    Ray ray;
    if (projection == Projection::Perspective) {
        const glm::dvec3 dirView(ndcX * h.x, ndcY * h.y, -1.0);
        ray.origin = glm::dvec3(worldFromViewM * glm::dvec4(0, 0, 0, 1));
        ray.direction = glm::normalize(glm::dvec3(worldFromViewM * glm::dvec4(dirView, 0.0)));
    } else {
        ray.origin = glm::dvec3(worldFromViewM * glm::dvec4(ndcX * h.x, ndcY * h.y, 0.0, 1.0));
        ray.direction = glm::normalize(glm::dvec3(worldFromViewM * glm::dvec4(0, 0, -1, 0)));
    }
    return ray;
}

Camera frameVolume(const VolumeGeometry& geometry, Projection projection) {
    Camera c;
    c.projection = projection;
    c.target = geometry.centerWorld();
    const double radius = 0.5 * geometry.diagonalLength();
    // 5% margin around the bounding sphere.
    constexpr double kMargin = 1.05;
    c.orthoHeight = 2.0 * radius * kMargin;
    c.distance = radius * kMargin / std::sin(glm::radians(0.5 * c.fieldOfViewDegrees));
    if (projection == Projection::Orthographic) c.distance = std::max(c.distance, 2.0 * radius);
    return c;
}

void fitToVolume(Camera& camera, const VolumeGeometry& geometry, double aspect) {
    constexpr double kMargin = 1.05;
    const EyeFrame f = eyeFrame(camera);
    const glm::dmat4 worldFromIndex = geometry.worldFromIndex();
    const glm::dvec3 lo = geometry.boxMinIndex(), hi = geometry.boxMaxIndex();
    double halfHeight = 0.0, distance = 0.0;
    const double tanHalf = std::tan(glm::radians(0.5 * camera.fieldOfViewDegrees));
    for (int corner = 0; corner < 8; ++corner) {
        const glm::dvec3 index((corner & 1) ? hi.x : lo.x, (corner & 2) ? hi.y : lo.y, (corner & 4) ? hi.z : lo.z);
        const glm::dvec3 d = glm::dvec3(worldFromIndex * glm::dvec4(index, 1.0)) - camera.target;
        const double x = std::abs(glm::dot(d, f.right)), y = std::abs(glm::dot(d, f.up));
        const double towardEye = glm::dot(d, f.toEye);
        const double extent = std::max(y, x / aspect) * kMargin;
        halfHeight = std::max(halfHeight, extent);
        distance = std::max(distance, towardEye + extent / tanHalf);
    }
    if (camera.projection == Projection::Orthographic) camera.orthoHeight = 2.0 * halfHeight;
    else camera.distance = distance;
}

}  // namespace volscope
