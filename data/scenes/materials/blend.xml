<!-- blendbsdf: three spheres on a diffuse floor under the sky map and a spot light:
     a diffuse/rough-metal blend (float weight), a blend of two diffuse colours whose
     weight is a checkerboard, a rough-metal/rough-plastic blend nested in twosided, and
     blends with delta lobes: diffuse/smooth copper and rough metal/smooth glass. -->
<scene version="3.0.0">
    <default name="spp" value="64"/>
    <default name="resx" value="160"/>
    <default name="resy" value="64"/>
    <integrator type="path">
        <integer name="max_depth" value="8"/>
    </integrator>
    <sensor type="perspective">
        <float name="fov" value="50"/>
        <transform name="to_world">
            <lookat origin="0, 1.8, 7.5" target="0, 0.5, 0" up="0, 1, 0"/>
        </transform>
        <sampler type="independent"><integer name="sample_count" value="$spp"/></sampler>
        <film type="hdrfilm">
            <integer name="width" value="$resx"/>
            <integer name="height" value="$resy"/>
            <rfilter type="tent"/>
        </film>
    </sensor>

    <emitter type="envmap">
        <string name="filename" value="sky.exr"/>
        <float name="scale" value="0.8"/>
    </emitter>
    <emitter type="spot">
        <transform name="to_world"><lookat origin="-2, 4, 3" target="0, 0, 0" up="0, 1, 0"/></transform>
        <rgb name="intensity" value="30, 27, 24"/>
        <float name="cutoff_angle" value="30"/>
    </emitter>

    <shape type="rectangle">
        <transform name="to_world"><scale value="20"/><rotate x="1" angle="-90"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.45"/></bsdf>
    </shape>

    <shape type="sphere">
        <point name="center" x="-3.2" y="0.6" z="0"/>
        <float name="radius" value="0.6"/>
        <bsdf type="blendbsdf">
            <float name="weight" value="0.35"/>
            <bsdf type="diffuse"><rgb name="reflectance" value="0.8, 0.2, 0.15"/></bsdf>
            <bsdf type="roughconductor"><float name="alpha" value="0.15"/><string name="material" value="Au"/></bsdf>
        </bsdf>
    </shape>
    <shape type="sphere">
        <point name="center" x="-1.6" y="0.6" z="0"/>
        <float name="radius" value="0.6"/>
        <bsdf type="blendbsdf">
            <texture name="weight" type="checkerboard">
                <rgb name="color0" value="0.1"/>
                <rgb name="color1" value="0.9"/>
                <transform name="to_uv"><scale x="6" y="3"/></transform>
            </texture>
            <bsdf type="diffuse"><rgb name="reflectance" value="0.2, 0.5, 0.8"/></bsdf>
            <bsdf type="diffuse"><rgb name="reflectance" value="0.9, 0.8, 0.3"/></bsdf>
        </bsdf>
    </shape>
    <shape type="sphere">
        <point name="center" x="0" y="0.6" z="0"/>
        <float name="radius" value="0.6"/>
        <bsdf type="twosided">
            <bsdf type="blendbsdf">
                <float name="weight" value="0.6"/>
                <bsdf type="roughconductor"><float name="alpha" value="0.3"/><string name="material" value="Cu"/></bsdf>
                <bsdf type="roughplastic"><float name="alpha" value="0.3"/><rgb name="diffuse_reflectance" value="0.7, 0.7, 0.2"/></bsdf>
            </bsdf>
        </bsdf>
    </shape>
    <shape type="sphere">
        <point name="center" x="1.6" y="0.6" z="0"/>
        <float name="radius" value="0.6"/>
        <bsdf type="blendbsdf">
            <float name="weight" value="0.4"/>
            <bsdf type="diffuse"><rgb name="reflectance" value="0.2, 0.6, 0.3"/></bsdf>
            <bsdf type="conductor"><string name="material" value="Cu"/></bsdf>
        </bsdf>
    </shape>
    <shape type="sphere">
        <point name="center" x="3.2" y="0.6" z="0"/>
        <float name="radius" value="0.6"/>
        <bsdf type="blendbsdf">
            <float name="weight" value="0.5"/>
            <bsdf type="roughconductor"><float name="alpha" value="0.2"/></bsdf>
            <bsdf type="dielectric"/>
        </bsdf>
    </shape>
</scene>
