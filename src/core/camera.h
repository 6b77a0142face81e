// The camera every renderer draws from: an orbit around a target in patient space, orthographic or perspective.
// Transforms are named destination-from-source (viewFromWorld, clipFromView), as in pbrt.
//
// View space: x right, y up, camera looking down -z (OpenGL's convention, so the GL renderers use these matrices
// as they are). Pixel (0,0) is the top-left of the image; pixel centres sit at (x + 0.5, y + 0.5).
#pragma once

#include <glm/glm.hpp>

#include "core/sampling.h"
#include "core/volume.h"

namespace volscope {

enum class Projection { Orthographic, Perspective };

struct Camera {
    glm::dvec3 target{0.0};
    // The view at azimuth = elevation = roll = 0: the eye looks from `target + distance * front`, with `up` up.
    // Defaults: from the patient's anterior (LPS -y), superior (+z) up, as 3D Slicer's default 3D view.
    glm::dvec3 front{0.0, -1.0, 0.0};
    glm::dvec3 up{0.0, 0.0, 1.0};
    double azimuthDegrees = 0.0;    // about `up`; +90 looks from the patient's left
    double elevationDegrees = 0.0;  // toward `up`; +90 looks from above
    double rollDegrees = 0.0;       // about the view axis
    double distance = 500.0;        // mm from target to eye
    double zoom = 1.0;              // magnification: 2 shows half the height
    Projection projection = Projection::Orthographic;
    double fieldOfViewDegrees = 30.0;  // vertical, perspective only
    double orthoHeight = 300.0;        // mm visible vertically at zoom 1, orthographic only

    glm::dvec3 eye() const;
    glm::dmat4 viewFromWorld() const;
    glm::dmat4 worldFromView() const { return glm::inverse(viewFromWorld()); }
    // OpenGL clip space with near/far planes chosen by the caller.
    glm::dmat4 clipFromView(double aspect, double nearPlane, double farPlane) const;
    // Half-extents at unit distance (perspective) or absolute (orthographic) of the view window.
    glm::dvec2 halfExtent(double aspect) const;

    // The world-space ray through the centre of pixel (x, y) of a width x height image. Orthographic rays start on
    // the plane through the eye, so that a volume anywhere in front is reached.
    Ray rayThroughPixel(double x, double y, int width, int height) const;
};

// A camera that frames the whole volume from any angle (the view window holds its bounding sphere), looking at it
// from the anterior with superior up as patient space defines them.
Camera frameVolume(const VolumeGeometry& geometry, Projection projection = Projection::Orthographic);

// Tightens the view to the volume box as seen from the camera's current direction, for an image of the given
// aspect (width / height), with a 5% margin: orthographic cameras get a smaller orthoHeight, perspective ones move
// to the nearest distance at which every box corner is in view. Zoom still applies on top.
void fitToVolume(Camera& camera, const VolumeGeometry& geometry, double aspect);

}  // namespace volscope
