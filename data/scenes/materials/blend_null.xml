<!-- blendbsdf holding null and mask: mask.xml's cut-outs written as blends. A leaf blending
     null and a twosided diffuse by a bitmap weight, a sphere blending gold with null at
     0.5 (null first, so the weight is the opacity's complement), a panel blending a
     checkerboard-masked diffuse with a rough plastic, and a null sphere. -->
<scene version="3.0.0">
    <default name="spp" value="64"/>
    <default name="resx" value="128"/>
    <default name="resy" value="64"/>
    <integrator type="path">
        <integer name="max_depth" value="6"/>
    </integrator>
    <sensor type="perspective">
        <float name="fov" value="45"/>
        <transform name="to_world">
            <lookat origin="0, 2.2, 6.5" target="0, 0.7, 0" up="0, 1, 0"/>
        </transform>
        <sampler type="independent"><integer name="sample_count" value="$spp"/></sampler>
        <film type="hdrfilm">
            <integer name="width" value="$resx"/>
            <integer name="height" value="$resy"/>
            <rfilter type="box"/>
        </film>
    </sensor>

    <emitter type="point">
        <point name="position" x="1.5" y="4" z="2"/>
        <rgb name="intensity" value="40, 36, 30"/>
    </emitter>
    <shape type="rectangle">
        <transform name="to_world">
            <scale value="0.8"/><rotate x="1" angle="90"/><translate value="-1.5, 4, 0"/>
        </transform>
        <emitter type="area"><rgb name="radiance" value="6, 7, 9"/></emitter>
    </shape>

    <shape type="rectangle">
        <transform name="to_world"><scale x="3" y="2"/><rotate x="1" angle="-90"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.5"/></bsdf>
    </shape>

    <shape type="rectangle">
        <transform name="to_world">
            <scale value="0.8"/><rotate y="1" angle="25"/><translate value="-1.7, 0.9, 0.3"/>
        </transform>
        <bsdf type="blendbsdf">
            <texture name="weight" type="bitmap">
                <string name="filename" value="../geometry/marker.png"/>
            </texture>
            <bsdf type="null"/>
            <bsdf type="twosided">
                <bsdf type="diffuse"><rgb name="reflectance" value="0.2, 0.7, 0.2"/></bsdf>
            </bsdf>
        </bsdf>
    </shape>

    <shape type="sphere">
        <point name="center" x="1.8" y="1.1" z="-1.2"/>
        <float name="radius" value="0.7"/>
        <bsdf type="blendbsdf">
            <float name="weight" value="0.35"/>
            <bsdf type="roughconductor"><float name="alpha" value="0.2"/><string name="material" value="Au"/></bsdf>
            <bsdf type="null"/>
        </bsdf>
    </shape>

    <shape type="rectangle">
        <transform name="to_world">
            <scale x="0.7" y="0.5"/><rotate x="1" angle="-90"/><translate value="0.6, 1.6, 0.6"/>
        </transform>
        <bsdf type="blendbsdf">
            <float name="weight" value="0.3"/>
            <bsdf type="mask">
                <texture name="opacity" type="checkerboard">
                    <rgb name="color0" value="0"/>
                    <rgb name="color1" value="0.9"/>
                    <transform name="to_uv"><scale x="4" y="3"/></transform>
                </texture>
                <bsdf type="diffuse"><rgb name="reflectance" value="0.8, 0.3, 0.2"/></bsdf>
            </bsdf>
            <bsdf type="roughplastic"><float name="alpha" value="0.2"/></bsdf>
        </bsdf>
    </shape>

    <shape type="sphere">
        <point name="center" x="-0.2" y="0.45" z="1.2"/>
        <float name="radius" value="0.45"/>
        <bsdf type="null"/>
    </shape>
</scene>
