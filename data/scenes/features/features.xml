<!-- A scene exercising the loader's features at once, so that one Mitsuba reference
     checks them all: a thin-lens camera with a crop window and a gaussian filter,
     bitmap (png) and checkerboard textures on an obj quad, a rectangle and a disk,
     spheres, a point light, a constant environment and an area light. -->
<scene version="3.0.0">
    <default name="spp" value="64"/>
    <integrator type="path">
        <integer name="max_depth" value="4"/>
    </integrator>
    <sensor type="thinlens">
        <float name="fov" value="35"/>
        <string name="fov_axis" value="y"/>
        <float name="aperture_radius" value="0.05"/>
        <float name="focus_distance" value="6"/>
        <transform name="to_world">
            <lookat origin="0.5, 2.5, 6" target="0, 0.3, 0" up="0, 1, 0"/>
        </transform>
        <sampler type="independent">
            <integer name="sample_count" value="$spp"/>
        </sampler>
        <film type="hdrfilm">
            <integer name="width" value="160"/>
            <integer name="height" value="120"/>
            <integer name="crop_offset_x" value="16"/>
            <integer name="crop_offset_y" value="8"/>
            <integer name="crop_width" value="128"/>
            <integer name="crop_height" value="96"/>
            <rfilter type="gaussian"/>
        </film>
    </sensor>

    <emitter type="constant">
        <rgb name="radiance" value="0.15, 0.18, 0.25"/>
    </emitter>
    <emitter type="point">
        <point name="position" x="-2" y="3" z="2"/>
        <rgb name="intensity" value="6, 5, 4"/>
    </emitter>

    <!-- Floor with a checkerboard. -->
    <shape type="rectangle">
        <transform name="to_world">
            <scale value="3"/>
            <rotate x="1" angle="-90"/>
        </transform>
        <bsdf type="diffuse">
            <texture type="checkerboard" name="reflectance">
                <rgb name="color0" value="0.7, 0.7, 0.7"/>
                <rgb name="color1" value="0.1, 0.2, 0.4"/>
                <transform name="to_uv">
                    <scale x="6" y="6"/>
                </transform>
            </texture>
        </bsdf>
    </shape>

    <!-- An obj quad standing up, showing the bitmap: orientation errors show as a mirrored marker. -->
    <shape type="obj">
        <string name="filename" value="obj_quad.obj"/>
        <transform name="to_world">
            <scale x="1.2" y="0.6" z="1"/>
            <translate x="-0.6" y="0.65" z="-1"/>
        </transform>
        <bsdf type="twosided">
            <bsdf type="diffuse">
                <texture type="bitmap" name="reflectance">
                    <string name="filename" value="gradient.png"/>
                    <string name="filter_type" value="nearest"/>
                </texture>
            </bsdf>
        </bsdf>
    </shape>

    <!-- The same bitmap on a rectangle (its own uv convention), bilinear. -->
    <shape type="rectangle">
        <transform name="to_world">
            <scale x="0.6" y="0.3" z="1"/>
            <rotate y="1" angle="-40"/>
            <translate x="1.4" y="0.35" z="-0.4"/>
        </transform>
        <bsdf type="diffuse">
            <texture type="bitmap" name="reflectance">
                <string name="filename" value="gradient.png"/>
            </texture>
        </bsdf>
    </shape>

    <shape type="sphere">
        <point name="center" x="0.4" y="0.35" z="0.6"/>
        <float name="radius" value="0.35"/>
        <bsdf type="diffuse">
            <rgb name="reflectance" value="0.8, 0.3, 0.2"/>
        </bsdf>
    </shape>

    <!-- A disk area light tilted towards the scene, and a small emissive sphere. -->
    <shape type="disk">
        <transform name="to_world">
            <scale value="0.4"/>
            <rotate x="1" angle="120"/>
            <translate x="1.2" y="2.2" z="1.0"/>
        </transform>
        <emitter type="area">
            <rgb name="radiance" value="4, 4, 3.5"/>
        </emitter>
    </shape>
    <shape type="sphere">
        <point name="center" x="-1.3" y="0.25" z="0.8"/>
        <float name="radius" value="0.15"/>
        <emitter type="area">
            <spectrum name="radiance" value="400:2, 500:6, 600:10, 700:3"/>
        </emitter>
    </shape>
</scene>
