<?xml version="1.0"?>
<!-- kestrel's geometry test scene (issue: real Mitsuba scenes load unmodified).
     serialized meshes (version 4 float and version 3 double, picked by shape_index),
     a PLY quad with uvs, a sphere and a cylinder turned by to_world under a
     checkerboard, a rectangle rotated about an axis that is not unit length (Mitsuba
     3 uses it as given), a cylinder area light, a mitchell filter, focus_distance on
     a perspective camera. The marker texture is asymmetric: a flipped or turned uv
     parameterization changes the picture. -->
<scene version="3.0.0">
    <default name="spp" value="64"/>
    <default name="resx" value="160"/>
    <default name="resy" value="120"/>

    <integrator type="path"><integer name="max_depth" value="6"/></integrator>

    <sensor type="perspective">
        <float name="fov" value="50"/>
        <float name="focus_distance" value="9"/>
        <transform name="to_world">
            <lookat origin="0, 3.5, 9" target="0, 0.8, 0" up="0, 1, 0"/>
        </transform>
        <ref id="sampler"/>
        <film type="hdrfilm">
            <integer name="width" value="$resx"/>
            <integer name="height" value="$resy"/>
            <rfilter type="mitchell"/>
        </film>
    </sensor>

    <texture type="bitmap" id="marker">
        <string name="filename" value="marker.png"/>
        <string name="filter_type" value="nearest"/>
    </texture>
    <bsdf type="diffuse" id="marked">
        <ref name="reflectance" id="marker"/>
    </bsdf>

    <!-- The floor. -->
    <shape type="rectangle">
        <transform name="to_world">
            <scale value="8"/>
            <rotate x="1" angle="-90"/>
        </transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.45, 0.45, 0.4"/></bsdf>
    </shape>

    <!-- Left: the quad of the version 4 file, standing, with the marker. -->
    <shape type="serialized">
        <string name="filename" value="meshes_v4.serialized"/>
        <integer name="shape_index" value="1"/>
        <transform name="to_world">
            <rotate y="1" angle="20"/>
            <translate x="-3.2" y="1.05" z="0"/>
        </transform>
        <ref id="marked"/>
    </shape>

    <!-- Right: the same quad as PLY. -->
    <shape type="ply">
        <string name="filename" value="quad.ply"/>
        <transform name="to_world">
            <rotate y="1" angle="-20"/>
            <translate x="3.2" y="1.05" z="0"/>
        </transform>
        <ref id="marked"/>
    </shape>

    <!-- The pyramids of both files: smooth normals computed, one faceted. -->
    <shape type="serialized">
        <string name="filename" value="meshes_v3_double.serialized"/>
        <transform name="to_world">
            <rotate x="1" angle="-90"/>
            <scale value="0.6"/>
            <translate x="-1.6" y="0" z="2.2"/>
        </transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.7, 0.3, 0.2"/></bsdf>
    </shape>
    <shape type="serialized">
        <string name="filename" value="meshes_v4.serialized"/>
        <integer name="shape_index" value="0"/>
        <boolean name="face_normals" value="true"/>
        <transform name="to_world">
            <rotate x="1" angle="-90"/>
            <scale value="0.6"/>
            <translate x="1.6" y="0" z="2.2"/>
        </transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.2, 0.3, 0.7"/></bsdf>
    </shape>

    <!-- A sphere turned by to_world: its uv turns with it. -->
    <shape type="sphere">
        <float name="radius" value="0.9"/>
        <transform name="to_world">
            <rotate x="1" angle="70"/>
            <rotate z="1" angle="35"/>
            <translate x="-0.9" y="1.0" z="-0.8"/>
        </transform>
        <bsdf type="diffuse">
            <texture type="checkerboard" name="reflectance">
                <rgb name="color0" value="0.8, 0.7, 0.1"/>
                <rgb name="color1" value="0.1, 0.2, 0.6"/>
                <transform name="to_uv"><scale x="6" y="3"/></transform>
            </texture>
        </bsdf>
    </shape>

    <!-- A cylinder from p0 to p1, turned again by to_world. -->
    <shape type="cylinder">
        <point name="p0" x="0" y="0" z="0"/>
        <point name="p1" x="0.3" y="1.6" z="0.2"/>
        <float name="radius" value="0.45"/>
        <transform name="to_world">
            <rotate y="1" angle="30"/>
            <translate x="1.2" y="0" z="-0.6"/>
        </transform>
        <bsdf type="twosided">
            <bsdf type="diffuse">
                <texture type="checkerboard" name="reflectance">
                    <rgb name="color0" value="0.9, 0.9, 0.9"/>
                    <rgb name="color1" value="0.6, 0.1, 0.1"/>
                    <transform name="to_uv"><scale x="8" y="4"/></transform>
                </texture>
            </bsdf>
        </bsdf>
    </shape>

    <!-- A rectangle rotated about (0, 1, 1), which Mitsuba 3 does not normalize. -->
    <shape type="rectangle">
        <transform name="to_world">
            <scale value="0.7"/>
            <rotate x="0" y="1" z="1" angle="25"/>
            <translate x="0" y="2.7" z="-2"/>
        </transform>
        <ref id="marked"/>
    </shape>

    <!-- Lights: a thin cylinder light, a rectangle overhead and a dim sky. -->
    <shape type="cylinder">
        <point name="p0" x="-2.5" y="3.6" z="1"/>
        <point name="p1" x="2.5" y="3.6" z="1"/>
        <float name="radius" value="0.06"/>
        <emitter type="area"><rgb name="radiance" value="14, 12, 9"/></emitter>
    </shape>
    <shape type="rectangle">
        <transform name="to_world">
            <scale value="1.2"/>
            <rotate x="1" angle="90"/>
            <translate x="0" y="6" z="3"/>
        </transform>
        <emitter type="area"><rgb name="radiance" value="6, 6, 6"/></emitter>
    </shape>
    <emitter type="constant"><rgb name="radiance" value="0.15, 0.18, 0.25"/></emitter>

    <sampler type="independent" id="sampler">
        <integer name="sample_count" value="$spp"/>
    </sampler>
</scene>
