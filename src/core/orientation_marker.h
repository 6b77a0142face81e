// An orientation triad for 3D views, as 3D Slicer's orientation marker: the patient's axes as the camera sees them,
// drawn onto the finished image so that every renderer's picture carries it the same way.
#pragma once

#include "core/camera.h"
#include "core/image.h"

namespace volscope {

// Draws, in the lower-left corner, the patient's left (L, red), posterior (P, green) and superior (S, blue) axes as
// lines from a common origin, each tipped with its letter; nearer axes are drawn over farther ones.
void drawOrientationMarker(Image& image, const Camera& camera);

}  // namespace volscope
