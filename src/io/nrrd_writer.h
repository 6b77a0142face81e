// NRRD writer: the one format volscope writes, because it keeps everything a Volume holds (voxel type, LPS
// geometry) and every tool in the field reads it.
#pragma once

#include <filesystem>

#include "core/volume.h"

namespace volscope {

// Writes `volume` as an attached NRRD (NRRD0005): its own voxel type, little endian, gzip or raw encoding,
// space left-posterior-superior with space directions (direction * spacing) and space origin. Volume::description
// goes to the "content" field and Volume::modality to the key/value "modality:=".
//
// NRRD has no field for a value mapping, so a non-identity ValueMapping is written as the key/value pairs
// "volscope_rescale_slope:=" and "volscope_rescale_intercept:=", which readVolume() applies again; the voxels stay
// as stored (an int16 CT stays int16). Other tools ignore these keys and see the stored values.
//
// The file is written to "<path>.part" beside the target and renamed over it when complete, so a failure never
// leaves a partial file under the target's name. Throws OutputError "<path>: <problem>".
void writeNrrd(const Volume& volume, const std::filesystem::path& path, bool gzip = true);

}  // namespace volscope
